"""The one error type for bad input."""


class SceneError(ValueError):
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
