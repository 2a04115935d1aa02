"""YAML recipes and the apt-run engine."""

from .engine import KINDS, Recipe, Stage, load_recipe, run_recipe

__all__ = ["KINDS", "Recipe", "Stage", "load_recipe", "run_recipe"]
