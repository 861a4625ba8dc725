"""Case schema and TOML loading."""
from .loader import case_from_dict, dump_case, load_case
from .schema import Case

__all__ = ["Case", "case_from_dict", "dump_case", "load_case"]
