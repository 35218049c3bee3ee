"""bus.redundant_reads: auto - read every position twice when the bus has the time for it."""

from dataclasses import replace

import pytest

from hexapod_gym.real.backend import REDUNDANT_READ_BUDGET, REDUNDANT_READ_PROBES
from hexapod_gym.real.config import ConfigError, example_config_path, load_config, parse_config
from hexapod_gym.real.hil import HilRig


def test_auto_is_the_default_and_bad_values_name_the_key():
    import yaml

    assert load_config().bus.redundant_reads == "auto"
    data = yaml.safe_load(example_config_path().read_text())
    assert data["bus"]["redundant_reads"] == "auto"
    data["bus"]["redundant_reads"] = "maybe"
    with pytest.raises(ConfigError, match=r"redundant_reads: true, false or auto, got 'maybe'"):
        parse_config(data)
    data["bus"]["redundant_reads"] = False
    assert parse_config(data).bus.redundant_reads is False


def _choose(config, timing: bool) -> tuple[str, bool, int]:
    with HilRig(config, timing=timing) as rig:
        be = rig.make_backend()
        try:
            assert be.configure_servos() == []  # return delay 0: the bus time of a real run
            before = be.bus.stats.transactions
            line = be.choose_redundant_reads()
            return line, be.bus.config.redundant_reads, be.bus.stats.transactions - before
        finally:
            be.close()


def test_auto_reads_twice_when_both_reads_fit_the_budget():
    line, on, n = _choose(None, timing=False)
    assert on and line.startswith("redundant position reads on (auto)"), line
    assert n == REDUNDANT_READ_PROBES


def test_auto_falls_back_to_one_read_when_the_bus_is_too_slow_and_says_what_would_fit():
    """With the USB2AX timing model two 18-servo reads take ~8 ms (return delay 0): over 60 %
    of 10 ms, within 60 % of 30 ms. A factory return delay (250: 0.5 ms per servo) would make
    them ~26 ms: the choice is made after configure_servos."""
    line, on, _ = _choose(None, timing=True)
    assert not on and line.startswith("redundant position reads off (auto)"), line
    assert "control_period_s >=" in line and f"{100 * REDUNDANT_READ_BUDGET:.0f} %" in line
    slow = replace(load_config(), control_period_s=0.03)
    line, on, _ = _choose(slow, timing=True)
    assert on, line
    two_ms = float(line.split("both reads take ")[1].split(" ms")[0])
    assert 6.0 < two_ms < 18.0, line


@pytest.mark.parametrize("setting", [True, False])
def test_an_explicit_setting_is_kept_without_probing(setting):
    cfg = load_config()
    cfg = replace(cfg, bus=replace(cfg.bus, redundant_reads=setting))
    line, on, n = _choose(cfg, timing=False)
    assert on is setting and n == 0 and line.endswith("(config)")
