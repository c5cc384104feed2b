import numpy as np
import pytest

from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.cli.main import main
from symcal.errors import CampaignError

HEADER = "kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length"
P = "point,S1,1,2,3,4,5,6,0.01,-0.02,150,"
D = "distance,D1,1,2,3,4,5,6,0,0,150,100"


def good_lines():
    return [HEADER] + [P.replace("1,2,3", f"{i},2,3") for i in range(1, 5)] + \
        [D, D.replace("1,2,3", "9,2,3")]


def test_round_trip(tmp_path, noisy_campaign):
    c = noisy_campaign[0]
    campaign_to_csv(c, tmp_path / "c.csv")
    back = campaign_from_csv(tmp_path / "c.csv", n_joints=6)
    np.testing.assert_array_equal(back.q, c.q)  # shortest repr round-trips exactly
    np.testing.assert_array_equal(back.xyz, c.xyz)
    np.testing.assert_array_equal(back.kind, c.kind)
    np.testing.assert_array_equal(np.isnan(back.length), np.isnan(c.length))
    assert back.distance_pairs.shape == (10, 2)
    assert back.line[0] == 2


def test_subset_keeps_line_numbers(noisy_campaign):
    c = noisy_campaign[0]
    rows = c.point_rows[::10]
    s = c.subset(rows)
    np.testing.assert_array_equal(s.line, c.line[rows])
    np.testing.assert_array_equal(s.q, c.q[rows])
    assert set(s.kind) == {"point"} and s.n_rows == len(rows)


def test_comments_and_blank_lines(tmp_path):
    lines = good_lines()
    lines.insert(1, "# a comment")
    lines.insert(3, "")
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    c = campaign_from_csv(tmp_path / "c.csv")
    assert c.n_rows == 6 and c.line[0] == 3 and c.line[1] == 5


def _case(lines_fn):
    return lines_fn(good_lines())


BAD = {
    "empty": (b"", "empty", None, None),
    "header only": ((HEADER + "\n").encode(), "header only", 1, None),
    "missing column": (("\n".join(l.rsplit(",", 1)[0] for l in good_lines()) + "\n").encode(),
                       "must end with x,y,z,length", 1, None),
    "extra column": (("\n".join([HEADER + ",extra"] + [l + ",0" for l in good_lines()[1:]]) + "\n").encode(),
                     "must end with x,y,z,length", 1, None),
    "short row": (("\n".join(good_lines()[:2] + ["point,S1,1,2,3"] + good_lines()[3:]) + "\n").encode(),
                  "too short", 3, 6),
    "non-numeric": (("\n".join(good_lines()[:3] + [P.replace(",3,", ",abc,")] + good_lines()[4:]) + "\n").encode(),
                    "'abc' is not a number", 4, 5),
    "nan": (("\n".join(good_lines()[:2] + [P.replace("0.01", "nan")] + good_lines()[3:]) + "\n").encode(),
            "not finite", 3, 9),
    "inf": (("\n".join(good_lines()[:2] + [P.replace("150", "inf")] + good_lines()[3:]) + "\n").encode(),
            "not finite", 3, 11),
    "unknown kind": (("\n".join(good_lines()[:2] + [P.replace("point", "contacts")] + good_lines()[3:]) + "\n").encode(),
                     "unknown kind 'contacts'", 3, 1),
    "distance group of 3": (("\n".join(good_lines() + [D]) + "\n").encode(), "has 3 rows", 6, 2),
    "distance group of 1": (("\n".join(good_lines()[:-1]) + "\n").encode(), "has 1 rows", 6, 2),
    "unequal lengths": (("\n".join(good_lines()[:-1] + [D.replace(",100", ",101")]) + "\n").encode(),
                        "differs from 100", 7, "length"),
    "wrong joint count": (("\n".join([HEADER.replace("q6,", "")] + [l.replace(",6,", ",") for l in good_lines()[1:]]) + "\n").encode(),
                          "5 joint columns", 1, 8),
    "too few sphere rows": (("\n".join(good_lines()[:1] + good_lines()[3:]) + "\n").encode(),
                            "needs at least 3", 2, 2),
    "binary garbage": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "binary", 3, None),
    "not utf-8": (b"kind,group\n\xff\xfe\xfa,x\n", "not UTF-8", 2, 1),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_campaigns(tmp_path, name):
    data, match, line, col = BAD[name]
    path = tmp_path / "bad.csv"
    path.write_bytes(data)
    with pytest.raises(CampaignError) as exc:
        campaign_from_csv(path, n_joints=6)
    e = exc.value
    assert match in str(e)
    assert e.file == str(path)
    assert e.line == line
    if col is not None:
        assert e.column == col


@pytest.mark.parametrize("name", list(BAD))
def test_cli_bad_campaign_exit_2_keeps_good_output(tmp_path, capsys, name):
    data = BAD[name][0]
    (tmp_path / "bad.csv").write_bytes(data)
    out = tmp_path / "result.json"
    out.write_text("GOOD EARLIER RESULT")
    code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "bad.csv"),
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("symcal: error: ") and "bad.csv" in err and BAD[name][1] in err
    assert out.read_text() == "GOOD EARLIER RESULT"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "result.json"]


def test_cli_malformed_model(tmp_path, capsys):
    (tmp_path / "m.toml").write_text("[[link]]\ntheta = \n")
    code = main(["solve", "--model", str(tmp_path / "m.toml"), "--data", "x.csv",
                 "--out", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert code == 2 and "m.toml" in err and "malformed TOML" in err and err.count("\n") == 1
    assert not (tmp_path / "r.json").exists()
