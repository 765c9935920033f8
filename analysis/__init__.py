"""Analysis layer of Tac-Nav: reads what the study wrote to disk; never imports ``study``."""
