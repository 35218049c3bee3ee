"""The AX-12A Present Load model (register 40-41): sign, 1/1023 quantisation, the
magnitude + direction-bit encoding, and the compliance margin's dead band."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.real import dynamixel_protocol as dp
from hexapod_gym.robot import ax12


def test_encoding_is_magnitude_in_bits_0_9_and_direction_in_bit_10():
    raw = ax12.encode_present_load(np.array([0.0, 1.0, -1.0, 0.5, -0.5, 1e-4, -1e-4, 2.0]))
    # 0.5 * 1023 = 511.5 -> 512 (round half to even on .5: rint(511.5) = 512)
    assert raw.tolist() == [0, 1023, 1023 | 0x400, 512, 512 | 0x400, 0, 0, 1023]
    assert raw.max() <= 2047 and raw.min() >= 0


def test_decode_matches_the_bus_driver_and_round_trips():
    words = np.arange(0, 2048)
    dec = ax12.decode_present_load(words)
    assert dec.tolist() == [dp.decode_load(int(w)) for w in words]
    # every representable level survives encode(decode(.)) (except -0, which reads 0)
    back = ax12.encode_present_load(dec)
    np.testing.assert_array_equal(back[words != 0x400], words[words != 0x400])
    with pytest.raises(ValueError, match="0..2047"):
        ax12.decode_present_load(np.array([2048]))
    with pytest.raises(ValueError, match="NaN"):
        ax12.encode_present_load(np.array([np.nan]))


def test_quantised_to_1023rd_steps():
    d = np.linspace(-1, 1, 2001)
    load = ax12.decode_present_load(ax12.encode_present_load(d))
    np.testing.assert_allclose(load * 1023, np.rint(load * 1023), atol=1e-9)
    assert np.abs(load - d).max() <= 0.5 / 1023 + 1e-12


def test_load_is_the_compliance_drive_with_its_sign_and_dead_band():
    p = ax12.AX12AParams()  # margin 1, punch 32, slope 32
    e = np.array([-100.0, -33.0, -2.0, -1.0, 0.0, 1.0, 2.0, 10.0, 33.0, 100.0])
    load = ax12.present_load(e, p)
    # dead band: inside the compliance margin (|e| <= 1 tick) no drive at all
    assert load[3] == 0.0 and load[4] == 0.0 and load[5] == 0.0
    # sign: a goal above the present position drives towards increasing ticks (positive)
    assert np.all(load[e > 1] > 0) and np.all(load[e < -1] < 0)
    # just past the margin: punch (32/1023) + one tick of the slope; saturated far out
    assert load[6] == pytest.approx(np.rint((32 + 991 / 32) * 1) / 1023, abs=1 / 1023)
    assert load[-1] == 1.0 and load[0] == -1.0
    np.testing.assert_array_equal(ax12.present_load(-e, p), -load)
    # torque limit caps the reading
    capped = ax12.present_load(np.array([100.0]), ax12.AX12AParams(torque_limit=512))
    assert capped[0] == pytest.approx(512 / 1023)
