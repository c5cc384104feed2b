"""Outputs, all or nothing: every output goes to a temporary file, and the renames happen
together at the end of the run, or not at all (an error, an interrupt, a failed rename)."""

import hashlib
import os

import pytest

from symcal._io import atomic_path, atomic_write, output_batch, staged, staged_folder
from symcal.cli.main import main
from symcal.errors import OutputError


def _hashes(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_a_failed_batch_writes_nothing_and_leaves_no_temporary_file(tmp_path, failure):
    (tmp_path / "a.json").write_text("good a")
    before = _hashes(tmp_path)
    with pytest.raises(failure):
        with output_batch():
            with atomic_write(tmp_path / "a.json") as fh:
                fh.write("new a")
            with atomic_write(tmp_path / "sub" / "b.csv") as fh:
                fh.write("new b")
            assert staged(tmp_path / "a.json").read_text() == "new a"  # readable meanwhile
            assert (tmp_path / "a.json").read_text() == "good a"  # not yet renamed
            raise failure
    assert _hashes(tmp_path) == before and not (tmp_path / "sub").exists()


def test_a_batch_renames_everything_at_the_end(tmp_path):
    with output_batch():
        with atomic_write(tmp_path / "a.json") as fh:
            fh.write("first")
        with atomic_write(tmp_path / "a.json") as fh:  # written twice: the last counts
            fh.write("second")
        with atomic_path(tmp_path / "c.yaml", suffix=".yaml") as tmp:
            assert tmp.suffix == ".yaml"
            tmp.write_text("c")
        assert not (tmp_path / "a.json").exists()
    assert _hashes(tmp_path).keys() == {"a.json", "c.yaml"}
    assert (tmp_path / "a.json").read_text() == "second"


def test_a_rename_that_fails_puts_back_the_ones_done(tmp_path):
    (tmp_path / "a.json").write_text("good a")
    (tmp_path / "b.json").write_text("good b")
    before = _hashes(tmp_path)
    with pytest.raises(OutputError, match="c.json: cannot write"):
        with output_batch():
            for name in ("a.json", "b.json", "c.json"):
                with atomic_write(tmp_path / name) as fh:
                    fh.write("new")
            (tmp_path / "c.json").mkdir()  # c.json became a folder meanwhile
            (tmp_path / "c.json" / "x").write_text("")
    assert _hashes(tmp_path) == before | {"c.json/x": hashlib.sha256(b"").hexdigest()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json", "c.json"]


def test_a_staged_folder_appears_at_the_end(tmp_path):
    out = tmp_path / "ex"
    with output_batch():
        with staged_folder(out) as stage:
            (stage / "images").mkdir()
            (stage / "images" / "a.png").write_bytes(b"png")
            with atomic_write(stage / "b.csv") as fh:
                fh.write("b")
        assert not (out / "b.csv").exists()
    assert _hashes(out) == {"images/a.png": hashlib.sha256(b"png").hexdigest(),
                            "b.csv": hashlib.sha256(b"b").hexdigest()}
    with pytest.raises(KeyboardInterrupt):
        with output_batch():
            with staged_folder(tmp_path / "ex2") as stage:
                (stage / "c.csv").write_text("c")
            raise KeyboardInterrupt
    assert not (tmp_path / "ex2").exists()


def test_solve_interrupted_after_its_first_output_leaves_every_file(tmp_path, capsys,
                                                                   monkeypatch, noisy_campaign):
    """Today's code wrote result.json, then stopped: half the outputs."""
    from symcal.measurements.campaign_csv import campaign_to_csv
    import symcal.cli.solve as solve

    campaign_to_csv(noisy_campaign[0], tmp_path / "c.csv")
    (tmp_path / "r.json").write_text("the good result")

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(solve, "_write_calibrated", interrupted)
    before = _hashes(tmp_path)
    code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "c.csv"), "--out",
                 str(tmp_path / "r.json"), "--model-out", str(tmp_path / "cal.toml"), "--quiet"])
    assert code == 130 and capsys.readouterr().err.strip() == "symcal: interrupted"
    assert _hashes(tmp_path) == before


def _unwritable(tmp_path):
    """A folder no file can be created in (root ignores a mode of 0o555: /sys then)."""
    from symcal._io import check_writable

    d = tmp_path / "locked"
    d.mkdir()
    d.chmod(0o555)
    if check_writable(d) is None:
        d.chmod(0o755)
        d = "/sys"
        if check_writable(d) is None:
            pytest.skip("no unwritable folder on this machine")
    return str(d)


def test_an_unwritable_output_is_refused_before_the_work(tmp_path, capsys, noisy_campaign):
    from symcal.measurements.campaign_csv import campaign_to_csv

    campaign_to_csv(noisy_campaign[0], tmp_path / "c.csv")
    (tmp_path / "r.json").write_text("the good result")
    locked = _unwritable(tmp_path)
    before = _hashes(tmp_path)
    for extra in (["--model-out", f"{locked}/cal.toml"], ["--plot", f"{locked}/r.png"]):
        code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "c.csv"), "--out",
                     str(tmp_path / "r.json"), "--quiet", *extra])
        err = capsys.readouterr()
        assert code == 2 and err.out == "", err  # refused before any work: no table printed
        lines = err.err.strip().splitlines()
        assert len(lines) == 1 and "cannot write in the folder" in lines[0], lines
        assert _hashes(tmp_path) == before
    assert main(["demo", "--out", f"{locked}/demo"]) == 2
    assert "cannot write in the folder" in capsys.readouterr().err
    assert main(["example", "--out", locked]) == 2


def test_an_output_named_like_a_folder_is_refused(tmp_path, capsys):
    """`--model-out models/` wrote a file named `models`."""
    os.chdir(tmp_path)
    (tmp_path / "in.csv").write_text("kind,group\n")
    for argv in (["solve", "--model", "tx60", "--data", "in.csv", "--out", "r.json",
                  "--model-out", "models/"],
                 ["simulate", "--model", "tx60", "--out", "out/", "--truth", "t.json"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is a folder: give a file name in it" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


def test_the_example_files_appear_together(tmp_path, monkeypatch):
    """An interrupt while `symcal example` renders leaves no partial folder (today's code
    left the chessboard views written before it)."""
    import symcal.sim.examples as examples

    def board(folder, camera, rng, n=14):  # fast stand-in for the rendered views
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "view00.png").write_bytes(b"png")
        return [folder / "view00.png"]

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(examples, "_board_views", board)
    monkeypatch.setattr(examples, "_sphere_images", interrupted)
    assert main(["example", "--out", str(tmp_path / "ex")]) == 130
    assert list(tmp_path.iterdir()) == []



def test_a_folder_of_fixed_names_does_not_replace_a_users_files(tmp_path, capsys):
    """A command that writes fixed names into a folder (``staged_folder(replace=False)``:
    `example`, `example-cell`): a different file of one of those names, or other files in a
    subfolder it fills, and nothing is written (InputError naming the file); the same files
    again are no clash; `symcal example` into a folder with the user's spheres.csv: exit 2,
    the file kept."""
    from symcal._io import output_batch, staged_folder
    from symcal.cli.main import main
    from symcal.errors import InputError

    def write(replace=False):
        with output_batch(), staged_folder(tmp_path, replace) as stage:
            (stage / "board").mkdir()
            (stage / "board" / "v0.png").write_text("view 0")
            (stage / "spheres.csv").write_text("name,x,y,z\n")

    (tmp_path / "spheres.csv").write_text("my spheres\n")
    with pytest.raises(InputError, match=r"1 file\(s\) it would replace \(spheres.csv\)"):
        write()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spheres.csv"]
    assert (tmp_path / "spheres.csv").read_text() == "my spheres\n"
    write(replace=True)
    assert (tmp_path / "spheres.csv").read_text() == "name,x,y,z\n"
    write()  # the same files: no clash
    (tmp_path / "board" / "mine.png").write_text("x")
    with pytest.raises(InputError, match="board/mine.png"):
        write()
    (tmp_path / "board" / "mine.png").unlink()
    (tmp_path / "spheres.csv").write_text("my spheres\n")
    assert main(["example", "--out", str(tmp_path)]) == 2
    assert "spheres.csv" in capsys.readouterr().err
    assert (tmp_path / "spheres.csv").read_text() == "my spheres\n"
