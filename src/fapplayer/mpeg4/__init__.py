"""The MPEG-4 facial animation standard as data: FAPs, feature points, FAPU, visemes, expressions."""
from .faps import FAP_GROUPS, FAPS, KINDS, N_FAPS, FapInfo, fap_info
from .highlevel import (EXPRESSIONS, FULL, HIGHLEVEL_FIELDS, HIGHLEVEL_NAMES, SELECTION_DEFAULTS, VISEMES, ExpressionInfo,
                        HighLevelField, VisemeInfo)

#: Loaded on first use: a stream is read and summarised (`fapplayer info`, held to 1.3x numpy's
#: start-up by bench_startup.py) without the FAPU and the feature points, which only a face needs.
_ON_USE = {"AU": "fapu", "FAPU_DEFINITIONS": "fapu", "Fapu": "fapu", "FapuDefinition": "fapu", "measure_fapu": "fapu",
           "FEATURE_POINTS": "feature_points", "FeaturePointInfo": "feature_points",
           "feature_point_info": "feature_points"}


def __getattr__(name: str):
    if name in _ON_USE:
        from importlib import import_module

        return getattr(import_module(f"{__name__}.{_ON_USE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "AU", "EXPRESSIONS", "FAPS", "FULL", "N_FAPS", "FAPU_DEFINITIONS", "FAP_GROUPS", "FEATURE_POINTS", "HIGHLEVEL_FIELDS",
    "HIGHLEVEL_NAMES", "KINDS", "SELECTION_DEFAULTS", "VISEMES", "ExpressionInfo", "FapInfo", "Fapu", "FapuDefinition",
    "FeaturePointInfo", "HighLevelField", "VisemeInfo", "fap_info", "feature_point_info", "measure_fapu",
]
