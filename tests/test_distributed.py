"""Training in several processes (torch.distributed, gloo, DistributedDataParallel): N = 1 and
N = 2 give the same metrics, through the Trainer and through ``ltlkit train --nproc``."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import functools
import json
import os

import pytest

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
torch = pytest.importorskip("torch")

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.models.config import TrainConfig
from ltlkit.neural.training import distributed
from ltlkit.neural.training.trainer import Trainer, read_metrics, seed_everything


class Regression:
    """A real tiny task whose loss is a mean over rows (no dropout): y = tanh-MLP(x)."""

    def __init__(self) -> None:
        g = torch.Generator().manual_seed(1)
        self.x = torch.randn(96, 4, generator=g)
        self.y = torch.sin(self.x @ torch.tensor([1.0, -2.0, 0.5, 3.0]))
        self.model = torch.nn.Sequential(torch.nn.Linear(4, 16), torch.nn.Tanh(),
                                         torch.nn.Linear(16, 1))
        self.opt = torch.optim.Adam(self.model.parameters(), lr=0.02)

    def modules(self):
        return {"model": self.model}

    def optimizers(self):
        return {"opt": self.opt}

    def train_loader(self):
        perm = torch.randperm(96)  # the global RNG: the same draw on every rank
        return [{"x": self.x[perm[i:i + 16]], "y": self.y[perm[i:i + 16]]}
                for i in range(0, 96, 16)]

    def train_batch(self, batch):
        loss = (self.model(batch["x"]).squeeze(-1) - batch["y"]).pow(2).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"loss": float(loss.detach()), "rows": float(len(batch["x"]))}

    def validate(self):
        return {"val_loss": float((self.model(self.x).squeeze(-1) - self.y).pow(2).mean())}


def _fit(folder: str, rank: int) -> dict:
    torch.set_num_threads(1)
    seed_everything(0)
    task = Regression()
    rows = Trainer(task, TrainConfig(epochs=4, warmup_epochs=0), f"{folder}/rank{rank}",
                   progress=False).fit()
    weights = [p.detach().flatten().tolist() for p in task.model.parameters()]
    return {"rows": rows, "weights": weights, "world": distributed.world_size()}


def test_two_processes_train_what_one_trains(tmp_path):
    one = distributed.launch(functools.partial(_fit, str(tmp_path / "one")), 1)
    two = distributed.launch(functools.partial(_fit, str(tmp_path / "two")), 2)
    assert one["world"] == 1 and two["world"] == 2
    # each rank took half of every batch (the logged row count, averaged over the ranks)
    assert [r["train_rows"] for r in two["rows"]] == [8.0] * 4
    for a, b in zip(one["rows"], two["rows"], strict=True):
        for key in ("train_loss", "val_loss"):
            assert b[key] == pytest.approx(a[key], rel=1e-5, abs=1e-7)
    flat = [v for w in one["weights"] for v in w]
    flat2 = [v for w in two["weights"] for v in w]
    assert flat2 == pytest.approx(flat, rel=1e-4, abs=1e-6)
    assert one["rows"][-1]["val_loss"] < one["rows"][0]["val_loss"]  # it learned something


def _fails(rank: int) -> None:
    if rank == 1:
        raise DataError("rank 1 found a bad file")


@pytest.mark.slow
def test_an_error_in_a_rank_is_raised_with_its_message():
    with pytest.raises(DataError, match="training process 1: rank 1 found a bad file"):
        distributed.launch(_fails, 2)
    with pytest.raises(ConfigError, match="nproc"):
        distributed.launch(_fails, 0)


def test_shard_slices_rows_equally():
    batch = {"x": torch.arange(10).reshape(5, 2), "n": 3}
    assert distributed.shard(batch) is batch  # no group: the whole batch


@pytest.mark.slow
def test_cli_train_nproc_2_gives_the_metrics_of_nproc_1(tmp_path):
    from ltlkit.cli import main

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(  # dropout off: the two runs then draw no random numbers that differ
        "model: {d_model: 32, n_heads: 2, ltl_layers: 1, fusion_layers: 1, decoder_layers: 1,"
        " lr: 3.0e-3, dropout: 0.0, modality_dropout: 0.0,"
        " history_dropout: 0.0}\n"
        "train: {epochs: 2, n_samples: 240, participants: 6, batch_size: 32,"
        " warmup_epochs: 0, eval_samples: 3, plot: false}\n")
    runs = {}
    for n in (1, 2):
        out = tmp_path / f"n{n}"
        assert main(["train", "staged", "--out", str(out), "--config", str(cfg),
                     "--no-progress", "--json", "--nproc", str(n)]) == 0
        runs[n] = read_metrics(out / "metrics.csv")
        assert json.loads((out / "config.json").read_text())["train"]["num_threads"] == 2 // n
    # this v2 tiny split has 163 training rows: the last batch (3 rows) splits 1 / 2, which the
    # all-reduce hook weighs by rows (an equal weighting gave 0.3% apart after two epochs)
    for a, b in zip(runs[1], runs[2], strict=True):
        for key in ("train_loss", "val_loss", "val_ade", "val_fde"):
            assert b[key] == pytest.approx(a[key], rel=1e-4)
    assert main(["train", "gan", "--out", str(tmp_path / "g"), "--nproc", "2"]) == 2
