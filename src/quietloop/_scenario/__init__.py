"""A scenario (plant, law, signals, box and run settings) and its file format: TOML reading and
writing and the schema reader.
"""

# names the other packages use (their face of this package)
from ._scenario import Scenario  # noqa: F401
from ._scenario_file import (  # noqa: F401
    PACKAGED_SCENARIOS,
    dump_scenario_toml,
    load_scenario,
    packaged_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from ._table import Table  # noqa: F401
from ._toml_files import flatten, packaged_files, read_toml  # noqa: F401
from ._values import is_integer, is_name, is_number  # noqa: F401
