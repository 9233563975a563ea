"""Parameter files: schema (pydantic) and loading."""

from .loader import (
    ConfigError,
    apply_overrides,
    dump_parameters,
    flatten_parameters,
    load_parameters,
    parameters_template,
    validate_parameters,
)
from .schema import Parameters

__all__ = [
    "ConfigError",
    "Parameters",
    "apply_overrides",
    "dump_parameters",
    "flatten_parameters",
    "load_parameters",
    "parameters_template",
    "validate_parameters",
]
