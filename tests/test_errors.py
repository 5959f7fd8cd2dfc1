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


def test_reading_an_input_allocates_its_size_not_its_cap(tmp_path):
    """read_input is bounded by its cap, but a small file costs its own size (a read of the cap at
    once allocated a GiB for every input, and under `ulimit -v` every command failed)."""
    import tracemalloc

    from fapplayer.errors import FapplayerError, read_input

    path = tmp_path / "small.fap"
    path.write_bytes(b"2.1 demo 25 3\n" * 100)
    tracemalloc.start()
    try:
        data = read_input(path, FapplayerError, "a FAP stream")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert data == path.read_bytes() and peak < 1 << 20
