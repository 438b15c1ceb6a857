"""One exception tree for hydrolog: the CLI turns every ``HydrologError`` into ``Error: ...``."""


class HydrologError(Exception):
    """Root of every error that hydrolog reports to a user (exit code 1)."""


class ConfigError(HydrologError):
    """A rig, scenario, study or map file is missing a key or holds a bad value."""


class LogReadError(HydrologError):
    """A log file cannot be read, or lacks the channels a command needs."""


class LogWriteError(HydrologError):
    """An output file cannot be written."""


class ModelError(HydrologError):
    """The rig model was asked for something outside its domain (e.g. a singular pose)."""


class ControlError(HydrologError):
    """A controller cannot run on the given rig or log (unknown name, missing channel)."""


class EstimationError(HydrologError):
    """The estimator cannot run on the given data."""


class VerdictError(EstimationError):
    """An estimate's verdict does not allow its figure: ``unusable``, or ``doubtful`` under
    ``--strict`` (docs/verdicts.md)."""


class LiveError(HydrologError):
    """Live mode stopped for a safety reason (watchdog, out-of-range value, bus error)."""


class FailIfTriggered(HydrologError):
    """A ``--fail-if`` threshold triggered."""
