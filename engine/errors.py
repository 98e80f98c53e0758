"""Exception types. Every error a user can cause names the file and what is wrong."""

from __future__ import annotations


class StrataposeError(Exception):
    """Base of all stratapose errors; the command line exits with ``exit_code``."""

    exit_code = 1


class InputError(StrataposeError):
    """Bad user input (file, flag, config): exit code 2."""

    exit_code = 2


class CalibrationError(InputError):
    """A calibration file is missing, malformed or physically impossible."""


class PersonFileError(InputError):
    """A person file ``people/<id>.toml`` is malformed."""


class SceneError(InputError):
    """A scene folder has problems; ``problems`` lists every one, each with its path."""

    def __init__(self, problems: list[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class BackendError(StrataposeError):
    """No OpenCL device, or a kernel build failed."""


class NoDeviceError(BackendError):
    """No OpenCL platform or device (``--backend auto`` falls back to NumPy only on this)."""


class PluginError(StrataposeError):
    """A plugin is broken or two plugins register the same name."""


class OutputError(StrataposeError):
    """The output cannot be written (full disk, unwritable folder): exit code 1; what was
    written before stays resumable."""
