"""Progress output: a bar on a terminal only; in a log (pipe, file, CI) a few plain lines."""
from __future__ import annotations

import inspect
import io
import json
import os
import subprocess
import sys
import textwrap

import pytest

from ltlkit import _progress
from ltlkit._progress import progress, progress_lines
from ltlkit.cli import main


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def terminal(monkeypatch):
    """Call it in the test to make stderr a terminal (a StringIO that says so); pytest resets
    ``sys.stderr`` between a fixture's setup and the test itself."""

    def make() -> FakeTerminal:
        fake = FakeTerminal()
        monkeypatch.setattr(sys, "stderr", fake)
        return fake

    return make


@pytest.fixture
def slow_clock(monkeypatch):
    """Every reading of the clock is 7 s after the last: a long loop, run fast."""
    now = [0.0]

    def tick() -> float:
        now[0] += 7.0
        return now[0]

    monkeypatch.setattr(_progress.time, "perf_counter", tick)


def _lines(err: str) -> list[str]:
    assert "\r" not in err and "\x1b" not in err  # no bar redraws, no cursor moves
    return err.splitlines()


def test_a_log_gets_a_start_and_an_end_line(capsys):
    with progress_lines():
        items = list(progress(range(5), desc="stage", unit="batch"))
    assert items == [0, 1, 2, 3, 4]
    lines = _lines(capsys.readouterr().err)
    assert lines[0] == "stage: started (5 batches)"
    assert lines[1].startswith("stage: 5 batches in ") and len(lines) == 2


def test_a_long_loop_logs_about_ten_lines(capsys, slow_clock):
    with progress_lines():
        bar = progress(range(10_000), desc="long", unit="pair")
        for i in bar:
            bar.set_postfix(last=i)
    lines = _lines(capsys.readouterr().err)
    assert 3 <= len(lines) <= 11, lines  # start, at most one per tenth, end
    assert lines[1].startswith("long: 1000/10000 pairs, ") and lines[1].endswith(" s, last=999")
    assert lines[-1].startswith("long: 10000 pairs in ") and lines[-1].endswith("last=9999")


def test_without_total_middle_lines_are_capped(capsys, slow_clock):
    with progress_lines():
        list(progress(iter(range(500)), desc="open-ended"))
    lines = _lines(capsys.readouterr().err)
    assert lines[0] == "open-ended: started (...)" and len(lines) <= 11
    assert lines[-1].startswith("open-ended: 500 items in")


def test_a_loop_left_early_says_where_it_stopped(capsys):
    with progress_lines():
        for i in progress(range(10), desc="cut", start_line=False):
            if i == 3:
                break
    lines = _lines(capsys.readouterr().err)
    assert len(lines) == 1 and lines[0].startswith("cut: stopped at 3/10 items in ")


def test_disabled_or_unshown_progress_writes_nothing(capsys):
    list(progress(range(3), desc="quiet", enabled=False))
    with progress_lines():
        list(progress(range(3), desc="off", enabled=False))
    list(progress(range(3), desc="not shown"))  # logged at INFO, which no handler shows
    assert capsys.readouterr().err == ""


def test_a_terminal_gets_a_tqdm_bar_and_no_lines(terminal):
    fake = terminal()
    with progress_lines():
        bar = progress(range(3), desc="bar", unit="batch")
        assert bar.is_bar
        list(bar)
    out = fake.getvalue()
    assert "\r" in out and "bar" in out  # tqdm drew (and cleared) the bar
    assert "started" not in out and "in 0." not in out


# -- users: the trainer, the CLI, the demo's training path --------------------------------------

torch = pytest.importorskip("torch")


class TinyTask:
    """A least-squares fit of 4 batches per epoch: the generic trainer's smallest pathway."""

    def __init__(self) -> None:
        g = torch.Generator().manual_seed(0)
        self.x = torch.randn(32, 3, generator=g)
        self.y = self.x.sum(-1)
        self.model = torch.nn.Linear(3, 1)
        self.opt = torch.optim.SGD(self.model.parameters(), lr=0.1)

    def modules(self):
        return {"model": self.model}

    def optimizers(self):
        return {"opt": self.opt}

    def train_loader(self):
        return [{"x": self.x[i:i + 8], "y": self.y[i:i + 8]} for i in range(0, 32, 8)]

    def train_batch(self, batch):
        loss = (self.model(batch["x"]).squeeze(-1) - batch["y"]).pow(2).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"loss": float(loss.detach())}

    def validate(self):
        return {"val_loss": float((self.model(self.x).squeeze(-1) - self.y).pow(2).mean())}


def _fit(tmp_path, epochs=3):
    from ltlkit.neural.models.config import TrainConfig
    from ltlkit.neural.training.trainer import Trainer

    with progress_lines():
        Trainer(TinyTask(), TrainConfig(epochs=epochs, warmup_epochs=0), tmp_path,
                progress=True).fit()


def test_training_logs_one_line_per_epoch(tmp_path, capsys):
    _fit(tmp_path, epochs=3)
    lines = _lines(capsys.readouterr().err)
    assert [line.split(":")[0] for line in lines] == ["epoch 1/3", "epoch 2/3", "epoch 3/3"]
    assert all(" 4 batches in " in line and ", loss=" in line for line in lines)


def test_training_on_a_terminal_draws_bars(tmp_path, terminal, monkeypatch):
    import tqdm

    made = []
    real = tqdm.tqdm

    def recording(*args, **kwargs):
        made.append(kwargs.get("desc"))
        return real(*args, **kwargs)

    monkeypatch.setattr(tqdm, "tqdm", recording)
    fake = terminal()
    _fit(tmp_path, epochs=2)
    assert made == ["epoch 1/2", "epoch 2/2"]
    assert "\r" in fake.getvalue() and "batches in" not in fake.getvalue()


def _pairs(tmp_path, rows):
    path = tmp_path / "p.jsonl"
    path.write_text("".join(json.dumps({"formula": "F a | b", "trace": [["b"], ["a"]]}) + "\n"
                            for _ in range(rows)))
    return path


def test_check_pairs_progress_in_a_log_is_lines(tmp_path, capsys):
    assert main(["check", "--pairs", str(_pairs(tmp_path, 60)), "--progress"]) == 0
    captured = capsys.readouterr()
    assert len(captured.out.splitlines()) == 61  # one line per pair, then the summary
    lines = _lines(captured.err)
    assert lines[0] == "checking p.jsonl: started (60 pairs)"
    assert lines[-1].startswith("checking p.jsonl: 60 pairs in ") and len(lines) == 2
    assert main(["check", "--pairs", str(_pairs(tmp_path, 60))]) == 0  # no --progress: none
    assert capsys.readouterr().err == ""


def test_check_pairs_on_a_terminal_draws_a_bar(tmp_path, capsys, terminal):
    fake = terminal()
    assert main(["check", "--pairs", str(_pairs(tmp_path, 60))]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 61 and out[0].startswith("1:")  # written through tqdm.write, clean
    assert "\r" in fake.getvalue() and "60/60" in fake.getvalue()


def _run(tmp_path, code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter, stderr to a file (as ``make demo > log 2>&1``)."""
    log = tmp_path / "stderr.log"
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", LTLKIT_CACHE=str(tmp_path / "cache"))
    with open(log, "w") as err:
        done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], stderr=err,
                              stdout=subprocess.PIPE, text=True, env=env, timeout=300,
                              check=False, cwd=tmp_path)
    done.stderr = log.read_text()
    return done


def test_cli_check_with_stderr_to_a_file(tmp_path):
    path = _pairs(tmp_path, 120)
    done = _run(tmp_path, f"""
        import sys
        from ltlkit.cli import main
        sys.exit(main(["check", "--pairs", {str(path)!r}, "--progress"]))
    """)
    assert done.returncode == 0, done.stderr
    assert len(done.stdout.splitlines()) == 121
    assert len(_lines(done.stderr)) == 2


@pytest.mark.slow
def test_demo_training_path_with_stderr_to_a_file(tmp_path):
    """The demo's path (a dataset built with demonstrations, then epochs) logged to a file."""
    done = _run(tmp_path, "import torch\n" + textwrap.dedent(inspect.getsource(TinyTask)) + """
from ltlkit._progress import progress_lines
from ltlkit.neural.data.kitchen import KitchenDataset
from ltlkit.neural.models.config import TrainConfig
from ltlkit.neural.training.trainer import Trainer

with progress_lines():
    KitchenDataset.build(12, seed=0, progress=True)
    Trainer(TinyTask(), TrainConfig(epochs=3, warmup_epochs=0), "run", progress=True).fit()
""")
    assert done.returncode == 0, done.stderr
    lines = _lines(done.stderr)
    assert lines[0].startswith("demonstrations: started (") and len(lines) <= 11 + 3
    assert [line.split(":")[0] for line in lines[-3:]] == ["epoch 1/3", "epoch 2/3", "epoch 3/3"]
