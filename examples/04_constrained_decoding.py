"""Example 4: an untrained model writes only valid LTL when the grammar masks its choices.

A randomly initialized next-token model over the kitchen's LTL vocabulary emits gibberish
such as ``G ) & ( pot U`` (and, fed no input, greedy decoding repeats one choice). The same
model, decoded through ``GrammarConstraint`` (the LALR table of ``grammar/ltl.lark`` masking
every step), emits only formulas that parse and fit
the length budget, under greedy, sampling and beam search alike. Semantic filters can also
refuse formulas Spot finds unsatisfiable or valid. We decode side by side and plot the share
of valid formulas and their lengths.
"""
import matplotlib.pyplot as plt
import torch
from _common import FAST, OUT

from ltlkit import Workspace
from ltlkit.grammar import (
    GrammarConstraint,
    LTLTokenizer,
    Unconstrained,
    beam_search,
    greedy_decode,
    sample_decode,
)

torch.manual_seed(0)
torch.set_num_threads(1)
N, MAX_LEN = (64, 16) if FAST else (512, 24)
tok = LTLTokenizer(Workspace.kitchen().aps)  # one token per kitchen proposition


class TinyLM(torch.nn.Module):
    """Untrained: embedding, running sum, linear head. ids (B, t) -> logits (B, t, V)."""

    def __init__(self, vocab: int, d: int = 32) -> None:
        super().__init__()
        self.embed, self.head = torch.nn.Embedding(vocab, d), torch.nn.Linear(d, vocab)

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        return self.head(torch.tanh(self.embed(ids).cumsum(dim=1)))  # (B, t, V)


model = TinyLM(tok.vocab_size).eval()
free = Unconstrained(tok, MAX_LEN)  # same interface, no grammar: what the model does alone
grammar = GrammarConstraint(tok, MAX_LEN)
filtered = GrammarConstraint(tok, MAX_LEN, reject=("unsatisfiable", "valid"))
gen = torch.Generator().manual_seed(1)
runs = {
    "free sampling": sample_decode(model, free, N, generator=gen),
    "grammar greedy": greedy_decode(model, grammar, N),
    "grammar sampling": sample_decode(model, grammar, N, temperature=1.5, generator=gen),
    "grammar top-5": sample_decode(model, grammar, N, top_k=5, generator=gen),
    "grammar beam 4": beam_search(model, grammar, max(N // 8, 4), beam_size=4),
    "+ Spot filters": sample_decode(model, filtered, max(N // 4, 8), generator=gen),
}

valid, lengths = {}, {}
for name, ids in runs.items():
    formulas = tok.decode_batch(ids, errors="none")  # None where the text does not parse
    valid[name] = 100.0 * sum(f is not None for f in formulas) / len(formulas)
    lengths[name] = [len(tok.formula_ids(r))
                     for r, f in zip(ids, formulas, strict=True) if f is not None]
    shown = [str(f) if f is not None else "INVALID: " + " ".join(tok.tokens(r)[1:8])
             for r, f in zip(ids[:2], formulas[:2], strict=False)]
    print(f"{name:>16}: {valid[name]:5.1f}% valid   e.g. {shown[0]!r}, {shown[1]!r}")

trivial = [f for f in tok.decode_batch(runs["+ Spot filters"])
           if f.equivalent("false", semantics="finite") or f.equivalent("true",
                                                                      semantics="finite")]
print(f"Spot-filtered samples equivalent to true/false: {len(trivial)} "
      "(possible only where the length budget left no alternative)")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
colors = ["tab:red"] + ["tab:green"] * (len(runs) - 1)
ax1.barh(list(valid), list(valid.values()), color=colors)
ax1.set_xlabel("formulas that parse (%)")
ax1.set_xlim(0, 100)
ax1.invert_yaxis()
ax1.set_title(f"untrained model, max_len {MAX_LEN}")
ax2.hist([lengths[k] for k in runs if lengths[k]], bins=[x + 0.5 for x in range(MAX_LEN - 1)],
         label=[k for k in runs if lengths[k]])
ax2.axvline(MAX_LEN - 1.5, color="k", ls="--", lw=1, label="budget: max_len - 2 tokens")
ax2.set_xlabel("formula length (tokens)")
ax2.set_ylabel("count")
ax2.legend(fontsize=8)
ax2.set_title("lengths of the valid formulas")
fig.savefig(OUT / "04_constrained_decoding.png", dpi=110)
print("plot:", OUT / "04_constrained_decoding.png")
