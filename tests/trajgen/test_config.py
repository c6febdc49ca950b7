import pytest

from trajgen.config import EnvConfig, GenerationConfig, action_to_cmd_ang, from_dict, replace_path
from trajgen.errors import ConfigError


def test_action_commands_are_the_seven_documented_yaw_rates():
    assert [action_to_cmd_ang(k) for k in range(7)] == [-2.25, -1.5, -0.75, 0.0, 0.75, 1.5, 2.25]


def test_unknown_keys_are_errors_with_their_full_path():
    with pytest.raises(ConfigError, match=r"env\.robot\.speed"):
        from_dict(GenerationConfig, {"env": {"robot": {"speed": 1.0}}})
    with pytest.raises(ConfigError, match="unknown config key 'env.nope'"):
        replace_path(GenerationConfig(), "env.nope", 1)


def test_nested_dict_round_trip_is_exact():
    cfg = replace_path(GenerationConfig(), "env.policy.margin_m", 0.6)
    again = from_dict(GenerationConfig, cfg.to_dict())
    assert again == cfg and again.env.policy.margin_m == 0.6
    assert again.content_hash() == cfg.content_hash()
    assert replace_path(cfg, "seed", 1).content_hash() != cfg.content_hash()
    # the version label does not change the bytes, so it does not change the hash
    assert replace_path(cfg, "dataset_version", "2.0").content_hash() == cfg.content_hash()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_shards": 0}, "n_shards: expected a positive value, got 0"),
        ({"per_shard": -3}, "per_shard: expected a positive value, got -3"),
        ({"train_fraction": 1.5}, r"train_fraction: expected a value in \[0, 1\], got 1.5"),
        ({"format": "csv"}, "format: expected 'parquet' or 'hdf5', got 'csv'"),
        ({"seed": -1}, "seed: expected a non-negative integer, got -1"),
    ],
)
def test_invalid_values_say_what_was_expected(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        GenerationConfig(**kwargs)


def test_train_split_is_seventy_of_one_hundred_by_default():
    assert GenerationConfig().n_train_shards == 70
    assert GenerationConfig(n_shards=10, train_fraction=0.5).n_train_shards == 5


def test_substeps_follow_dt_and_physics_timestep():
    cfg = EnvConfig()
    assert cfg.substeps == round(cfg.dt_s / cfg.physics.timestep_s) == 6


def test_start_square_must_fit_in_the_arena():
    with pytest.raises(ConfigError, match="start_half_width_m"):
        EnvConfig(start_half_width_m=3.0)
