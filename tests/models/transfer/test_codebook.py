import numpy as np
import torch

from ccfg.kg import touch_code as tc
from ccfg.models.transfer.codebook import Codebook, knn_graph, segment, smooth_decode
from ccfg.models.transfer.data import bits_to_codes, code_bits


def test_bits_round_trip():
    codes = torch.tensor([0, 8, tc.from_text("110,111,111,111,111,1"), 65535])
    assert torch.equal(bits_to_codes(code_bits(codes)), codes)
    assert code_bits(torch.tensor(8)).tolist() == [0, 0, 0, 1] + [0] * 12  # index distal is bit 3


def test_decode_snaps_to_the_most_likely_known_code():
    trigger, grip = tc.from_text("000,100,000,000,000,0"), tc.from_text("110,000,111,111,111,1")
    book = Codebook.from_codes([trigger, grip])
    assert book.codes.tolist() == sorted([0, trigger, grip])
    logits = (code_bits(torch.tensor([grip, trigger, 0])) * 2 - 1) * 4
    logits[0, 0] = -4.0  # one wrong bit: still the grip
    logits[1, 15] = 3.0  # a stray palm bit: still the trigger (the code with the palm differs in 10 more bits)
    assert book.decode(logits).tolist() == [grip, trigger, 0]


def test_smoothing_and_segments():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(200, 3)) * 0.01
    b = rng.normal(size=(200, 3)) * 0.01 + [0.2, 0, 0]
    pts = np.concatenate([a, b])
    knn = knn_graph(pts, 8)
    assert knn.shape == (400, 8) and (knn[:, 0] == np.arange(400)).all()
    book = Codebook.from_codes([8])
    logits = torch.full((400, 16), -5.0)
    logits[200:, 3] = 5.0
    logits[5] = logits[300]  # one noisy point in the first blob
    codes = smooth_decode(book, logits, knn)
    assert (codes[:200] == 0).all() and (codes[200:] == 8).all()
    noisy = codes.copy()
    noisy[[7, 9]] = 8  # a region of two points is merged away
    clean, part, part_codes = segment(noisy, knn, min_points=5)
    assert (clean == codes).all()
    assert sorted(part_codes.tolist()) == [0, 8] and len(np.unique(part)) == 2
    assert all((clean[part == p] == part_codes[p]).all() for p in range(2))
