"""The numpy fast path of the TST agrees with the eager model (forward, batch, stream)."""

import numpy as np
import pytest
import torch

from twin.data.normalise import Normaliser
from twin.estimation.checkpoint import Checkpoint, predict_m
from twin.estimation.fast import FastTST
from twin.estimation.registry import build_model

torch.set_num_threads(1)


def _tst(seed: int = 0, pos_scale: float = 1.0) -> torch.nn.Module:
    torch.manual_seed(seed)
    m = build_model("transformer", 32, 128)
    with torch.no_grad():
        m.pos.mul_(pos_scale)
        m.train()
        m(torch.randn(16, 128, 32))  # batch-norm running statistics off their defaults
    return m.eval()


def _normaliser() -> Normaliser:
    rng = np.random.default_rng(1)
    return Normaliser(
        rng.uniform(300, 600, 32),
        rng.uniform(30, 90, 32),
        np.array([0.0, -0.05, -0.28, 0.05, -0.1, -0.5]),
        np.array([0.05, 0.05, 0.03, 0.1, 0.1, 0.08]),
        100,
    )


def _counts(n: Normaliser, shape, seed=0, scale=1.0):
    z = np.random.default_rng(seed).normal(size=shape) * scale
    return np.clip(np.rint(n.counts_mean + n.counts_std * z), 0, 1023)


def _eager(m, n, counts):
    ck = Checkpoint(m, "transformer", 32, 128, n)
    return predict_m(ck, torch.from_numpy(n.counts(counts))).numpy()


def test_forward_matches_eager():
    m, n = _tst(), _normaliser()
    windows = _counts(n, (6, 128, 32))
    fast = FastTST(m, n)
    out = np.stack([fast.forward(w) for w in windows])
    np.testing.assert_allclose(out, _eager(m, n, windows), atol=1e-5, rtol=0)


def test_large_scores_take_the_stable_path():
    # Strong positional encodings and inputs push attention scores beyond exp's range.
    m, n = _tst(pos_scale=3000.0), _normaliser()
    windows = _counts(n, (3, 128, 32), scale=3.0)
    fast = FastTST(m, n)
    out = np.stack([fast.forward(w) for w in windows])
    assert fast.layers[0]._stable_calls_left > 0  # it did fall back
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, _eager(m, n, windows), atol=1e-4, rtol=0)


def test_batch_matches_eager():
    m, n = _tst(1), _normaliser()
    windows = _counts(n, (7, 128, 32), seed=2)
    out = FastTST(m, n).forward_batch(windows)
    np.testing.assert_allclose(out, _eager(m, n, windows), atol=1e-5, rtol=0)


def test_batch_estimates_do_not_depend_on_the_batch():
    m, n = _tst(1), _normaliser()
    windows = _counts(n, (7, 128, 32), seed=2)
    fast = FastTST(m, n)
    whole = fast.forward_batch(windows)
    assert fast.n_stable_layer_calls == 0  # the claim holds on the optimistic path
    parts = np.concatenate([fast.forward_batch(windows[:3]), fast.forward_batch(windows[3:])])
    one_by_one = np.stack([fast.forward(w) for w in windows])
    np.testing.assert_array_equal(whole, parts)
    np.testing.assert_array_equal(whole, one_by_one)


def test_push_streams_the_last_window():
    m, n = _tst(2), _normaliser()
    frames = _counts(n, (300, 32), seed=3)
    fast = FastTST(m, n)
    outs = [fast.push(f) for f in frames]
    assert all(o is None for o in outs[:127]) and outs[127] is not None
    ends = [127, 128, 200, 299]
    ref = _eager(m, n, np.stack([frames[e - 127 : e + 1] for e in ends]))
    np.testing.assert_allclose(np.stack([outs[e] for e in ends]), ref, atol=1e-5, rtol=0)
    fast.reset()
    assert fast.push(frames[0]) is None


def test_rejects_other_models():
    with pytest.raises(TypeError, match=r"needs a transformer\.Model"):
        FastTST(build_model("fcnn", 32, 128), _normaliser())


@pytest.mark.parametrize("norm", ["batch", "layer"])
@pytest.mark.parametrize("readout", ["flatten", "mean", "last"])
@pytest.mark.parametrize("embed_kernel", [1, 5])
def test_norms_read_outs_and_embeddings_match_the_eager_model(norm, readout, embed_kernel):
    torch.manual_seed(3)
    params = {"norm": norm, "readout": readout, "embed_kernel": embed_kernel}
    # The heads' dropout at their input shifts their layers' indices; in eval it is gone.
    params["head_dropout_at"] = "input" if embed_kernel > 1 else "hidden"
    m = build_model("transformer", 32, 128, params)
    with torch.no_grad():
        m.train()
        m(torch.randn(16, 128, 32))
        for module in m.modules():
            if isinstance(module, torch.nn.LayerNorm):  # gains and biases off 1 and 0
                module.weight.uniform_(0.5, 1.5)
                module.bias.uniform_(-0.3, 0.3)
    m.eval()
    n = _normaliser()
    counts = _counts(n, (4, 128, 32))
    fast = FastTST(m, n)
    x = torch.from_numpy(n.counts(counts).astype(np.float32))
    with torch.no_grad():
        eager = predict_m(Checkpoint(m, "transformer", 32, 128, n), x).numpy()
    assert np.abs(fast.forward_batch(counts) - eager).max() < 1e-5
    assert np.abs(fast.forward(counts[1]) - eager[1]).max() < 1e-5
    for row in np.concatenate([counts[0][:50], counts[1]]):  # past the ring's wrap
        streamed = fast.push(row)
    assert np.abs(streamed - eager[1]).max() < 1e-5
