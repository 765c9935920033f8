"""Benchmark suites behind ``tacnav bench``.

Each module listed in :data:`SUITES` defines ``run(quick: bool) -> dict`` that
returns JSON-serialisable figures (medians, ratios, units in the key names).
"""

SUITES: dict[str, str] = {
    "cksvm": "study.bench.cksvm",
    "decoder": "study.bench.decoder",
    "realtime": "study.bench.realtime",
    "robot_link": "study.bench.robot_link",
    "voice": "study.bench.voice",
}
