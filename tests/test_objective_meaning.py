"""warpfly/objective.py: an objective's base species file holds exactly one species, and a shipped objective is
found by its bare name only (issue 28: mutants the tuner's tests let through)."""

import pytest

from warpfly import tune
from warpfly.errors import ConfigError

OBJECTIVE = """
[search]
species = "{species}"
candidates = 4
rounds = 1
seconds = 1.0

[parameters]
pitch_lag = [-0.5, 0.5]

[[target]]
flight = "table1.B"
measure = "speed"
at_s = 1.0
min = -10.0
max = 10.0
"""

ONE = """
[species.mine]
flight_type = "fluttering"
mass_g = 0.3
wing_area_cm2 = 13.0
wing_length_cm = 5.0
k_p = 0.58
pitch_up_deg = 30
pitch_down_deg = -20
k_offset = 1.0
turn_rate_deg_s = 166
phi_max_deg = 30
flap_max_up_deg = 90
flap_max_down_deg = -75
flap_min_up_deg = 5
flap_min_down_deg = -5
feather_up_deg = 20
feather_down_deg = -5
freq_max_hz = 15
freq_min_hz = 7
cp_radius_cm = 1.0
psi_up_deg = 60
psi_down_deg = -80
"""


@pytest.mark.parametrize("tables, found", [(1, None), (0, 0), (2, 2)])
def test_the_base_species_file_holds_exactly_one_species(tmp_path, tables, found):
    text = "" if tables == 0 else ONE if tables == 1 else ONE + ONE.replace("species.mine", "species.other")
    (tmp_path / "sp.toml").write_text(text)
    (tmp_path / "obj.toml").write_text(OBJECTIVE.format(species="sp.toml"))
    if found is None:
        assert tune.load_objective(tmp_path / "obj.toml").base.mass_g == 0.3
    else:
        with pytest.raises(ConfigError, match=rf"expected one \[species.NAME\] table, found {found}"):
            tune.load_objective(tmp_path / "obj.toml")
