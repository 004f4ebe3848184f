"""The suite as JUnit XML: one test case per scene and judged metric, so that CI systems
show failures natively (testsuites > testsuite per scene > testcase, with <failure> or
<error>). The counts are reports.summary's, the same the Markdown prints."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .summary import checks, scene_labels


def suite_junit(suite) -> str:
    cases = checks(suite)
    root = ET.Element("testsuites", name=f"crossrender: {suite.name}", tests=str(len(cases)),
                      failures=str(sum(c.status == "fail" for c in cases)),
                      errors=str(sum(c.status == "error" for c in cases)), time=f"{suite.wall_seconds:.3f}")
    by_scene: dict[str, list] = {}
    for case in cases:
        by_scene.setdefault(case.scene, []).append(case)
    times = {label: r.wall_seconds for label, r in zip(scene_labels(suite), suite.results)}
    for scene, scene_cases in by_scene.items():
        element = ET.SubElement(root, "testsuite", name=scene, tests=str(len(scene_cases)),
                                failures=str(sum(c.status == "fail" for c in scene_cases)),
                                errors=str(sum(c.status == "error" for c in scene_cases)),
                                time=f"{times.get(scene, 0.0):.3f}")
        for case in scene_cases:
            testcase = ET.SubElement(element, "testcase", classname=f"crossrender.{scene}", name=case.name)
            if case.status == "fail":
                ET.SubElement(testcase, "failure", message=case.message, type="accuracy").text = case.message
            elif case.status == "error":
                ET.SubElement(testcase, "error", message=case.message, type="crash").text = case.message
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
