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


@pytest.mark.parametrize(
    "data, message",
    [
        ({"n_shards": 2.5}, "n_shards: expected an integer, got 2.5"),
        ({"per_shard": 1e3}, "per_shard: expected an integer, got 1000.0"),
        ({"seed": True}, "seed: expected an integer, got True"),
        ({"env": 5}, "config section env: expected a mapping, got 5"),
        ({"env": {"dt_s": "abc"}}, "dt_s: expected a number, got 'abc'"),
        ({"env": {"dt_s": float("inf")}}, "dt_s: expected a finite number, got inf"),
        ({"env": {"robot": {"forward_speed_mps": float("nan")}}}, "forward_speed_mps: expected a finite number"),
        ({"env": {"noise": {"enabled": "yes"}}}, "enabled: expected true or false, got 'yes'"),
    ],
)
def test_wrong_types_and_non_finite_values_are_config_errors(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(GenerationConfig, data)


def test_physics_dt_must_be_a_whole_number_of_physics_steps():
    with pytest.raises(ConfigError, match=r"whole multiple of physics.timestep_s.*ratio 7.5"):
        EnvConfig(dt_s=0.25)
    assert EnvConfig(dt_s=0.4).substeps == 12
    assert EnvConfig(backend="kinematic", dt_s=0.25).dt_s == 0.25  # the kinematic backend has no physics step


def test_splits_round_half_up_and_never_come_out_empty():
    assert GenerationConfig(n_shards=5, train_fraction=0.5).n_train_shards == 3
    with pytest.raises(ConfigError, match="leaves the train split empty"):
        GenerationConfig(n_shards=10, train_fraction=0.04)
    assert GenerationConfig(n_shards=3, train_fraction=1.0).n_train_shards == 3
