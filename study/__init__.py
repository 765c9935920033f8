"""Study layer of Tac-Nav: protocol, sessions, calibration, storage, console, CLI."""
