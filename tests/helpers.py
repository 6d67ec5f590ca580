"""Small configurations for tests: the same code as the full run, fewer and shorter runs."""

from replication.config import Config


def tiny_config(seed: int = 0, **evaluation) -> Config:
    """The quick configuration made smaller still."""
    quick = Config.quick_config(seed=seed)
    return quick.replace(
        view={"demos": 150, "eval_every": 50},
        evaluation={"seeds": 2, "bootstrap": 200, "ablation_seeds": 1, "ablation_demos": 60,
                    "rendered_check_demos": 2, "parallel_right": (0.15, 0.3), "angles": (0.0, 105.0), **evaluation})
