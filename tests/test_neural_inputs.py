"""The neural side's readers hold to the same rules as the core's: a key given twice, a YAML
alias or a CSV field over the size limit is a typed error naming the file, never a silent
guess or a ``_csv.Error`` traceback."""
from __future__ import annotations

import pytest

from ltlkit._io import CSV_FIELD_LIMIT
from ltlkit.errors import CheckpointError, ConfigError, DataError
from ltlkit.neural.data.natsgld import METADATA_COLUMNS, load_natsgld
from ltlkit.neural.data.nl2ltl import load_nl2ltl
from ltlkit.neural.models.config import load_run_config
from ltlkit.neural.training.experiment import read_run
from ltlkit.neural.training.trainer import read_metrics

BIG = "x" * (CSV_FIELD_LIMIT + 10)


@pytest.mark.parametrize("name, text, match", [
    ("c.yaml", "train:\n  epochs: 2\n  epochs: 3\n", "twice"),
    ("c.yaml", "a: &x [1, 2]\nb: *x\n", "alias"),
    ("c.json", '{"train": {"epochs": 2, "epochs": 3}}', "twice"),
    ("c.json", '{"train": ', "invalid JSON"),
])
def test_run_config_files_refuse_duplicates_and_aliases(tmp_path, name, text, match):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        load_run_config("gan", path)
    assert str(path) in str(info.value)


def test_run_files_with_a_key_twice_are_malformed(tmp_path):
    (tmp_path / "config.json").write_text('{"kind": "gan", "kind": "ltl"}')
    (tmp_path / "meta.json").write_text("{}")
    with pytest.raises(CheckpointError, match=r"config\.json.*twice"):
        read_run(tmp_path)


def test_metrics_csv_with_an_oversized_field_is_a_typed_error(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text(f'epoch,loss\n1,"{BIG}"\n')
    with pytest.raises(CheckpointError, match=r"metrics\.csv.*line 2"):
        read_metrics(path)
    path.write_text("epoch,loss\n1,0.5\n\n2,0.25\n")
    assert read_metrics(path) == [{"epoch": 1, "loss": 0.5}, {"epoch": 2, "loss": 0.25}]


def test_natsgld_metadata_with_an_oversized_field_names_file_and_line(tmp_path):
    (tmp_path / "events").mkdir()
    (tmp_path / "natsgld_metadata_v1.1.csv").write_text(
        ",".join(METADATA_COLUMNS) + f'\n1,1,40,0,{"0" * 32},2000,3000,"{BIG}\n')
    with pytest.raises(DataError, match=r"natsgld_metadata_v1\.1\.csv: line 2"):
        load_natsgld(tmp_path)


def test_natsgld_events_with_a_key_twice_are_refused(tmp_path):
    (tmp_path / "events").mkdir()
    (tmp_path / "natsgld_metadata_v1.1.csv").write_text(",".join(METADATA_COLUMNS) + "\n")
    (tmp_path / "events" / "p40.dat").write_text('{"data": {}, "data": {}}')
    (tmp_path / "natsgld_metadata_v1.1.csv").write_text(
        ",".join(METADATA_COLUMNS) + f"\n1,1,40,0,{'0' * 32},2000,3000,grab it\n")
    with pytest.raises(DataError, match=r"p40\.dat: not valid JSON.*twice"):
        load_natsgld(tmp_path)


def test_nl2ltl_csv_with_an_oversized_field_names_file_and_line(tmp_path):
    path = tmp_path / "pairs.csv"
    path.write_text(f'pattern_type,props,utterance,ltl_formula\nvisit,a,"{BIG}",F a\n')
    with pytest.raises(DataError, match=r"pairs\.csv: line 2"):
        load_nl2ltl(path)
