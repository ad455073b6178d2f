"""Torch decoding helpers and the transformers LogitsProcessor, on untrained models."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from ltlkit.errors import ConfigError
from ltlkit.grammar import (
    GrammarConstraint,
    LTLLogitsProcessor,
    LTLTokenizer,
    Unconstrained,
    beam_search,
    greedy_decode,
    sample_decode,
)

APS = ["pot", "pan", "stove", "sink"]
MAX_LEN = 18


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny models on a shared machine: more torch threads only contend."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


class TinyLM(torch.nn.Module):
    """Untrained next-token model: embedding, running mean, linear; optional context (B, d)."""

    def __init__(self, vocab: int, d: int = 16) -> None:
        super().__init__()
        self.embed = torch.nn.Embedding(vocab, d)
        self.out = torch.nn.Linear(d, vocab)

    def forward(self, ids, context=None):  # ids (B, t) -> logits (B, t, V)
        h = self.embed(ids).cumsum(dim=1)  # (B, t, d)
        if context is not None:
            h = h + context[:, None, :]
        return self.out(torch.tanh(h))


@pytest.fixture(scope="module")
def setup():
    torch.manual_seed(0)
    tok = LTLTokenizer(APS)
    return tok, GrammarConstraint(tok, MAX_LEN), TinyLM(tok.vocab_size)


def _all_valid(tok: LTLTokenizer, ids) -> None:
    assert ids.dtype == torch.long and ids.shape[1] <= MAX_LEN
    assert (ids[:, 0] == tok.sos_id).all()
    assert ((ids == tok.eos_id).sum(dim=1) == 1).all()
    assert None not in tok.decode_batch(ids, errors="none")


def test_greedy_sample_and_beam_emit_only_valid_formulas(setup) -> None:
    tok, c, model = setup
    _all_valid(tok, greedy_decode(model, c, 16))
    gen = torch.Generator().manual_seed(1)
    sampled = sample_decode(model, c, 64, temperature=1.5, generator=gen)
    _all_valid(tok, sampled)
    assert len({tok.decode_text(r) for r in sampled}) > 30
    _all_valid(tok, sample_decode(model, c, 32, top_k=3, generator=gen))
    ids, scores = beam_search(model, c, 8, beam_size=4, return_scores=True)
    _all_valid(tok, ids)
    assert scores.shape == (8,) and torch.isfinite(scores).all()
    _all_valid(tok, beam_search(model, c, 4, beam_size=3, length_penalty=1.0))


def test_beam_search_beats_greedy_on_total_log_probability(setup) -> None:
    _, c, model = setup

    def logprob(ids):
        total = torch.zeros(ids.shape[0])
        state = c.start(ids.shape[0])
        for j in range(1, ids.shape[1]):
            logits = model(ids[:, :j])[:, -1]
            allowed = torch.from_numpy(c.mask(state))
            lp = torch.log_softmax(logits.masked_fill(~allowed, float("-inf")), dim=-1)
            step = lp.gather(1, ids[:, j:j + 1])[:, 0]
            total += torch.where(torch.from_numpy(state.done), 0.0, step)
            state = c.advance(state, ids[:, j].numpy())
        return total

    with torch.no_grad():
        greedy = logprob(greedy_decode(model, c, 4))
        beam = logprob(beam_search(model, c, 4, beam_size=6))
    assert (beam >= greedy - 1e-4).all()


def test_context_is_passed_and_repeated_per_beam(setup) -> None:
    """Each row decodes under its own context: the batch gives what each row gives alone
    (so the beams of row i see context i, not a neighbour's), and the context changes
    what is decoded."""
    tok, c, model = setup
    context = 3 * torch.randn(5, 16, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        greedy = tok.decode_batch(greedy_decode(model, c, context=context), errors="none")
        beams = tok.decode_batch(beam_search(model, c, context=context, beam_size=3),
                                 errors="none")
        alone = [(tok.decode_batch(greedy_decode(model, c, context=row[None]))[0],
                  tok.decode_batch(beam_search(model, c, context=row[None], beam_size=3))[0])
                 for row in context]
        plain = tok.decode_batch(greedy_decode(model, c, 5), errors="none")
    assert None not in greedy and None not in beams
    assert list(zip(greedy, beams, strict=True)) == alone
    assert len(set(greedy)) > 1 and greedy != plain  # the context is read


def test_unconstrained_model_mostly_emits_invalid_text(setup) -> None:
    tok, _, model = setup
    free = Unconstrained(tok, MAX_LEN)
    ids = sample_decode(model, free, 64, generator=torch.Generator().manual_seed(2))
    decoded = tok.decode_batch(ids, errors="none")
    assert sum(f is None for f in decoded) > 32


@pytest.mark.parametrize(("call", "message"), [
    (lambda m, c: sample_decode(m, c, 2, temperature=0.0), "temperature must be > 0"),
    (lambda m, c: sample_decode(m, c, 2, top_k=0), "top_k must be a positive int"),
    (lambda m, c: beam_search(m, c, 2, beam_size=0), "beam_size must be a positive int"),
    (lambda m, c: greedy_decode(m, c), "give batch_size, or a context"),
    (lambda m, c: greedy_decode(lambda ids: torch.zeros(ids.shape[0], 3), c, 2),
     r"model must return logits \(B, t, V=\d+\)"),
])
def test_bad_arguments(setup, call, message: str) -> None:
    _, c, model = setup
    with pytest.raises(ConfigError, match=message):
        call(model, c)


@pytest.fixture(scope="module")
def gpt2(setup):
    transformers = pytest.importorskip("transformers")
    tok = setup[0]
    config = transformers.GPT2Config(
        vocab_size=tok.vocab_size, n_positions=MAX_LEN + 2, n_embd=32, n_layer=1, n_head=2,
        bos_token_id=tok.sos_id, eos_token_id=tok.eos_id, pad_token_id=tok.pad_id)
    torch.manual_seed(3)
    return transformers.GPT2LMHeadModel(config).eval()


@pytest.mark.parametrize("mode", ["greedy", "beam", "sample"])
def test_logits_processor_makes_gpt2_emit_valid_formulas(setup, gpt2, mode: str) -> None:
    from transformers import LogitsProcessorList

    tok, c, _ = setup
    B = 6
    prompt = torch.full((B, 1), tok.sos_id, dtype=torch.long)
    options = {"greedy": {"do_sample": False}, "beam": {"do_sample": False, "num_beams": 3},
               "sample": {"do_sample": True, "top_k": 0, "temperature": 2.0}}[mode]
    out = gpt2.generate(prompt, attention_mask=torch.ones_like(prompt),
                        max_new_tokens=MAX_LEN - 1, pad_token_id=tok.pad_id,
                        eos_token_id=tok.eos_id,
                        logits_processor=LogitsProcessorList([LTLLogitsProcessor(c)]),
                        **options)
    assert out.shape[1] <= MAX_LEN
    assert None not in tok.decode_batch(out, errors="none")


def test_logits_processor_maps_token_ids(setup) -> None:
    tok, c, _ = setup
    V = tok.vocab_size
    shift = [i + 5 for i in range(V)]  # LTL id i is model id i + 5
    proc = LTLLogitsProcessor(c, token_ids=shift)
    scores = torch.zeros(2, V + 5)
    out = proc(torch.full((2, 1), 99), scores)
    allowed = torch.from_numpy(c.mask(c.start(2)))
    assert torch.isinf(out[:, :5]).all()
    assert (torch.isfinite(out[:, 5:]) == allowed).all()
    with pytest.raises(ConfigError, match=f"must give {V} distinct model ids"):
        LTLLogitsProcessor(c, token_ids=[0] * V)


class _HostMasks:
    """The constraint without ``cost_rows``: the helpers then copy its host mask over, as
    they did before the masks were computed on the device (the reference)."""

    def __init__(self, constraint) -> None:
        self.c = constraint
        self.tokenizer, self.max_len, self.vocab_size = (constraint.tokenizer,
                                                         constraint.max_len,
                                                         constraint.vocab_size)

    def start(self, batch_size):
        return self.c.start(batch_size)

    def mask(self, state):
        return self.c.mask(state)

    def advance(self, state, next_ids):
        return self.c.advance(state, next_ids)


@pytest.mark.parametrize("precompute", [True, False])
def test_device_masks_give_the_same_outputs_as_host_masks(setup, precompute: bool) -> None:
    """Masks gathered on the device from the cost table equal the host masks, so every
    helper's output is unchanged; without precompute, signatures evaluated during the decode
    add rows and the device table follows."""
    tok, _, model = setup
    c = GrammarConstraint(tok, MAX_LEN, precompute=precompute)
    host = _HostMasks(c)
    assert c.cost_rows(c.start(2)) is not None
    for k in (0, 1):
        assert torch.equal(greedy_decode(model, c, 16), greedy_decode(model, host, 16))
        got = [sample_decode(model, x, 16, temperature=3.0,
                             generator=torch.Generator().manual_seed(k)) for x in (c, host)]
        assert torch.equal(*got)
        (ids_a, sc_a), (ids_b, sc_b) = (beam_search(model, x, 5, beam_size=3,
                                                    return_scores=True) for x in (c, host))
        assert torch.equal(ids_a, ids_b) and torch.equal(sc_a, sc_b)
    reject = GrammarConstraint(tok, MAX_LEN, reject=("unsatisfiable",))
    assert reject.cost_rows(reject.start(1)) is None  # decided on the host


@pytest.mark.parametrize("mode", ["greedy", "beam", "sample"])
def test_logits_processor_masks_equal_a_replay_of_each_prefix(setup, gpt2, mode: str) -> None:
    """At every generate step the processor's mask is the constraint's mask of the row's
    prefix replayed from <sos> (the stateless form), through beam reordering."""
    from transformers import LogitsProcessorList

    tok, c, _ = setup
    proc = LTLLogitsProcessor(c)
    calls = []

    def checked(input_ids, scores):
        out = proc(input_ids, scores)
        want = torch.as_tensor(c.mask(input_ids.numpy()))  # the prompt is <sos>
        assert torch.equal(torch.isfinite(out), torch.isfinite(scores) & want)
        calls.append(int(input_ids.shape[1]))
        return out

    B = 4
    prompt = torch.full((B, 1), tok.sos_id, dtype=torch.long)
    options = {"greedy": {"do_sample": False}, "beam": {"do_sample": False, "num_beams": 3},
               "sample": {"do_sample": True, "top_k": 0, "temperature": 2.0}}[mode]
    gpt2.generate(prompt, attention_mask=torch.ones_like(prompt), max_new_tokens=MAX_LEN - 1,
                  pad_token_id=tok.pad_id, eos_token_id=tok.eos_id,
                  logits_processor=LogitsProcessorList([checked]), **options)
    assert len(calls) > 2
