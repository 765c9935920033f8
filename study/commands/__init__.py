"""One module per ``tacnav`` subcommand.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Heavy imports happen inside ``run``.
"""

COMMANDS: dict[str, str] = {
    "demo": "study.commands.demo",
    "evaluate": "study.commands.evaluate",
    "calibrate": "study.commands.calibrate",
    "session": "study.commands.session",
    "analyze": "study.commands.analyze",
    "fake-stretch": "study.commands.fake_stretch",
    "fake-skin": "study.commands.fake_skin",
    "voice": "study.commands.voice",
    "bench": "study.commands.bench",
    "participant": "study.commands.participant",
    "status": "study.commands.status",
    "protocol": "study.commands.protocol",
    "check": "study.commands.check",
    "export": "study.commands.export",
}
