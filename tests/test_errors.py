"""The error classes: one home, one line for the user, the matching built-in, safe to pickle."""
import pickle

import pytest

from fapplayer import errors


@pytest.mark.parametrize("cls, builtin", [
    (errors.FapFormatError, ValueError), (errors.FaceFormatError, ValueError),
    (errors.MissingFeaturePointsError, LookupError), (errors.BackendError, RuntimeError),
    (errors.OutputError, OSError), (errors.DffdError, ValueError), (errors.OutsideHullError, ValueError),
])
def test_each_error_is_also_its_builtin(cls, builtin):
    exc = cls("expected a number, found 'x'", "s.fap", 7)
    assert isinstance(exc, errors.FapplayerError) and isinstance(exc, builtin)
    assert str(exc) == exc.user_message() == "s.fap:7: expected a number, found 'x'"
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls and (back.reason, back.path, back.line) == (exc.reason, exc.path, exc.line)


def test_the_other_modules_reexport_the_same_classes():
    from fapplayer.dffd import DffdError, OutsideHullError

    assert DffdError is errors.DffdError and OutsideHullError is errors.OutsideHullError


def test_an_unreadable_input_is_one_error_naming_what_it_should_be(tmp_path):
    from fapplayer.speech.readers import read_pho
    from fapplayer.stream import read_fap

    for read, error, kind in ((read_fap, errors.FapFormatError, "a .fap stream"),
                              (read_pho, errors.PhoneFormatError, "a phoneme timing file")):
        with pytest.raises(error, match=f"is a directory, not {kind}") as folder:
            read(tmp_path)
        assert folder.value.path == str(tmp_path)
        with pytest.raises(error, match="no such file"):
            read(tmp_path / "missing")
