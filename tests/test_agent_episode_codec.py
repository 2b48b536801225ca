"""Episode codec: observations round-trip bit for bit, whatever they hold, and real ones shrink."""

import numpy as np
import pytest

from imagine_phys.agent import episode_codec

T1, HALF = 51, 120


def layout_episodes(n: int, seed: int) -> np.ndarray:
    """Episodes in the env's layout: o_t with columns 0..9 moving and the rest fixed, then o_t − o_0 in float32."""
    rng = np.random.default_rng(seed)
    frames = np.repeat(rng.normal(size=(n, 1, HALF)).astype(np.float32), T1, axis=1)
    frames[:, :, :10] = rng.normal(size=(n, T1, 10)).astype(np.float32)
    return np.concatenate([frames, frames - frames[:, :1]], axis=2)


def assert_bits_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype == np.float32
    np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))


def test_layout_episodes_keep_only_the_moving_columns_of_o_t() -> None:
    obs = layout_episodes(7, seed=0)
    packed = episode_codec.encode(obs, np.arange(7))
    assert packed["dynamic_columns"].tolist() == list(range(10))
    assert packed["per_step"].shape == (7, T1, 10) and packed["per_episode"].shape == (7, HALF - 10)
    assert packed["verbatim"].size == 0
    out = np.full_like(obs, np.nan)
    episode_codec.decode(packed, out, np.arange(7))
    assert_bits_equal(out, obs)


def test_anything_else_round_trips_bit_for_bit() -> None:
    obs = layout_episodes(1100, seed=1)  # more than one chunk
    obs[3, :, HALF + 5] += 1e-3  # a second half that is not o_t − o_0
    obs[4, 7, 60] = np.nan  # a NaN in a fixed column (it then moves)
    obs[5, :, 70] = -0.0  # signed zeros: equal as floats, not as bits
    obs[5, 0, 70] = 0.0
    obs[5, :, HALF + 70] = obs[5, :, 70] - obs[5, 0, 70]
    obs[1090, 9, 100] = np.float32(1e-45)  # a subnormal in the last chunk, with its difference
    obs[1090, :, HALF + 100] = obs[1090, :, 100] - obs[1090, 0, 100]
    obs[6, :, HALF:] = np.random.default_rng(2).normal(size=(T1, HALF))
    rows = np.random.default_rng(3).permutation(1300)[:1100]  # scattered slots of a larger ring
    ring = np.zeros((1300, T1, 2 * HALF), dtype=np.float32)
    ring[rows] = obs
    packed = episode_codec.encode(ring, rows)
    assert sorted(packed["verbatim"].tolist()) == [3, 4, 6]  # the NaN breaks o_t − o_0 too: NaN − x is NaN
    assert {60, 70, 100} <= set(packed["dynamic_columns"].tolist())
    out = np.zeros_like(ring)
    episode_codec.decode(packed, out, rows)
    assert_bits_equal(out, ring)


def test_empty_and_bad_inputs() -> None:
    ring = np.zeros((4, T1, 2 * HALF), dtype=np.float32)
    packed = episode_codec.encode(ring, np.zeros(0, dtype=np.int64))
    episode_codec.decode(packed, ring, np.zeros(0, dtype=np.int64))
    with pytest.raises(ValueError, match="D even"):
        episode_codec.encode(np.zeros((2, T1, 241), dtype=np.float32), np.arange(2))
    with pytest.raises(ValueError, match="target holds"):
        episode_codec.decode(packed, np.zeros((4, T1, 200), dtype=np.float32), np.arange(0))
