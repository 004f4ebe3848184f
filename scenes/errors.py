"""Bad input: the one base class of every error that means "the user's input is wrong,
or this machine lacks an optional part" (the CLI's exit code 2). Anything else that
escapes is a crash (exit 3): a renderer's own ValueError is never taken for bad input."""


class BadInput(ValueError):
    """The user's input is wrong, or the machine lacks an optional part: one line that
    names the file and the field (or the option) and what to do."""


class SceneError(BadInput):
    """Bad input: names the file, the field path and what is wrong, in one line.

    ``str(err)`` is ``"<file>: <field.path>: <problem>"``; the CLI prints exactly that
    and exits with code 2.
    """

    def __init__(self, file: str | None, field: str | None, problem: str):
        self.file = file or "<string>"
        self.field = field or ""
        self.problem = problem
        where = f"{self.file}: {self.field}" if self.field else self.file
        super().__init__(f"{where}: {problem}")
