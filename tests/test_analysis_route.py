"""famcli.analysis.route against hand-worked score matrices and brute-force references."""

from __future__ import annotations

import numpy as np
import pytest

from famcli.analysis.route import (
    best_matches, chance_recall_at_k, ground_truth_by_order, ground_truth_by_pose, local_contrast_normalise,
    precision_recall, recall_at_k, top_matches, sequence_match_scores, sequence_scores,
)
from famcli.infra.errors import ParameterError


# -- ground truth ---------------------------------------------------------------

def test_ground_truth_by_pose_is_horizontal_distance_inclusive():
    query = [[0.0, 0.0], [3.0, 4.0]]
    reference = [[0.0, 0.5], [0.0, 0.6], [3.0, 0.0]]
    # distances: q0 → 0.5, 0.6, 3; q1 → √(9+12.25)=4.61, √(9+11.56)=4.53, 4
    truth = ground_truth_by_pose(query, reference, tolerance_m=0.5)
    assert truth.tolist() == [[True, False, False], [False, False, False]]
    assert ground_truth_by_pose(query, reference, 4.0).tolist() == [[True, True, True], [False, False, True]]


def test_ground_truth_by_order():
    truth = ground_truth_by_order(3, 5, tolerance_frames=1)
    assert truth.astype(int).tolist() == [[1, 1, 0, 0, 0], [1, 1, 1, 0, 0], [0, 1, 1, 1, 0]]
    assert ground_truth_by_order(7, 2, 0)[2:].sum() == 0  # beyond the reference's end: no true frame


# -- recall@k -------------------------------------------------------------------

# rows: queries, columns: reference frames (higher = more familiar)
HAND_SCORES = np.array([
    [0.9, 0.1, 0.5, 0.3],  # true {0}: ranked 1st
    [0.2, 0.8, 0.7, 0.1],  # true {2}: ranked 2nd (after 0.8)
    [0.4, 0.3, 0.2, 0.1],  # true {3}: ranked 4th
    [0.5, 0.5, 0.0, 0.0],  # true {1}: tied with frame 0, which ranks first → 2nd
    [0.0, 0.0, 0.0, 1.0],  # no true frame: left out
])
HAND_TRUTH = np.zeros_like(HAND_SCORES, dtype=bool)
for q, r in ((0, 0), (1, 2), (2, 3), (3, 1)):
    HAND_TRUTH[q, r] = True


def test_recall_at_k_hand_worked():
    # first-hit ranks 1, 2, 4, 2 over 4 queries with a true frame
    r = recall_at_k(HAND_SCORES, HAND_TRUTH, top_k=5)
    np.testing.assert_allclose(r, [1 / 4, 3 / 4, 3 / 4, 1.0, 1.0])


def test_recall_at_k_counts_any_true_frame_in_the_top_k():
    truth = np.zeros((1, 4), dtype=bool)
    truth[0, [2, 3]] = True  # scores 0.5 (2nd) and 0.3 (3rd) of [0.9, 0.1, 0.5, 0.3]
    np.testing.assert_allclose(recall_at_k(HAND_SCORES[:1], truth, 3), [0.0, 1.0, 1.0])


def test_recall_without_any_true_frame_is_nan():
    assert np.isnan(recall_at_k(HAND_SCORES, np.zeros_like(HAND_TRUTH), 2)).all()


def test_chance_recall_hand_worked():
    one = np.eye(4, dtype=bool)  # one true frame among 4: k / 4
    np.testing.assert_allclose(chance_recall_at_k(one, 5), [0.25, 0.5, 0.75, 1.0, 1.0])
    two = np.array([[1, 1, 0, 0]], dtype=bool)  # miss with 1 pick 2/4; with 2 picks (2/4)(1/3)
    np.testing.assert_allclose(chance_recall_at_k(two, 3), [0.5, 1 - 1 / 6, 1.0])


def test_chance_recall_matches_shuffled_rankings():
    rng = np.random.default_rng(3)
    truth = ground_truth_by_order(30, 30, 2)
    trials = [recall_at_k(rng.random((30, 30)), truth, 5) for _ in range(400)]
    np.testing.assert_allclose(np.mean(trials, axis=0), chance_recall_at_k(truth, 5), atol=0.02)


def test_best_matches_first_on_ties():
    index, confidence = best_matches(HAND_SCORES)
    assert index.tolist() == [0, 1, 0, 0, 3]
    np.testing.assert_allclose(confidence, [0.9, 0.8, 0.4, 0.5, 1.0])


def test_top_matches_hand_worked():
    index, score = top_matches(HAND_SCORES[:4], 3)
    assert index.tolist() == [[0, 2, 3], [1, 2, 0], [0, 1, 2], [0, 1, 2]]  # row 3: 0.5, 0.5 tie, then 0, 0
    np.testing.assert_allclose(score, [[0.9, 0.5, 0.3], [0.8, 0.7, 0.2], [0.4, 0.3, 0.2], [0.5, 0.5, 0.0]])
    assert top_matches(HAND_SCORES, 9)[0].shape == (5, 4)  # at most every reference frame


# -- precision-recall -------------------------------------------------------------

def test_precision_recall_hand_worked():
    # best matches, by confidence: 0.9 right, 0.8 wrong, 0.7 right, 0.6 (no true frame) wrong, 0.5 right;
    # 4 queries have a true frame.
    scores = np.array([[0.9, 0.0, 0.0], [0.1, 0.8, 0.0], [0.0, 0.0, 0.7], [0.6, 0.0, 0.0], [0.0, 0.5, 0.2]])
    truth = np.zeros(scores.shape, dtype=bool)
    for q, r in ((0, 0), (1, 0), (2, 2), (4, 1)):
        truth[q, r] = True
    pr = precision_recall(scores, truth)
    np.testing.assert_allclose(pr.threshold, [0.9, 0.8, 0.7, 0.6, 0.5])
    np.testing.assert_allclose(pr.precision, [1, 1 / 2, 2 / 3, 2 / 4, 3 / 5])
    np.testing.assert_allclose(pr.recall, [1 / 4, 1 / 4, 2 / 4, 2 / 4, 3 / 4])
    # AP = 0.25·1 + 0.25·(2/3) + 0.25·0.6; F1 at the last point 2·0.6·0.75/1.35 = 2/3
    assert pr.auc == pytest.approx(0.25 + 0.25 * 2 / 3 + 0.25 * 0.6)
    assert pr.f1_max == pytest.approx(2 / 3)
    assert pr.n_positive == 4


def test_precision_recall_ties_are_one_threshold():
    scores = np.array([[1.0, 0.0], [0.0, 1.0]])
    truth = np.array([[True, False], [True, False]])  # first right, second wrong, same confidence
    pr = precision_recall(scores, truth)
    assert pr.precision.tolist() == [0.5] and pr.recall.tolist() == [0.5]


def test_average_precision_agrees_with_scikit_learn():
    from sklearn.metrics import average_precision_score

    rng = np.random.default_rng(0)
    scores = rng.normal(size=(60, 25))
    truth = ground_truth_by_order(60, 25, 40)  # every query has a true frame
    truth[:, ::3] = True
    pr = precision_recall(scores, truth)
    index, confidence = best_matches(scores)
    correct = truth[np.arange(60), index]
    assert pr.auc == pytest.approx(average_precision_score(correct, confidence) * correct.mean())


# -- SeqSLAM ----------------------------------------------------------------------

def test_local_contrast_normalise_hand_worked():
    # row [1, 2, 4, 8], radius 1: windows [1,2], [1,2,4], [2,4,8], [4,8] (sample s.d.)
    out = local_contrast_normalise([[1.0, 2.0, 4.0, 8.0]], radius=1)
    expected = [(1 - 1.5) / np.sqrt(0.5), (2 - 7 / 3) / np.sqrt(21 / 9), (4 - 14 / 3) / np.sqrt(84 / 9),
                (8 - 6) / np.sqrt(8)]
    np.testing.assert_allclose(out[0], expected)


def test_local_contrast_normalise_matches_a_loop():
    rng = np.random.default_rng(1)
    D = rng.normal(5.0, 2.0, size=(4, 17))
    out = local_contrast_normalise(D, radius=5)
    for q in range(4):
        for r in range(17):
            w = D[q, max(0, r - 5): r + 6]
            assert out[q, r] == pytest.approx((D[q, r] - w.mean()) / w.std(ddof=1))


def test_local_contrast_normalise_flat_window_is_zero():
    assert np.array_equal(local_contrast_normalise(np.full((2, 6), 3.0), radius=2), np.zeros((2, 6)))


def _straight_route(n_queries, n_reference, true_reference, distractor):
    # contrast-normalised differences: 0 is the local mean, −1 on the true path, one −2.5 distractor
    D = np.zeros((n_queries, n_reference))
    for q, r in enumerate(true_reference):
        D[q, r] = -1.0
    D[distractor] = -2.5
    return D


def test_sequence_recovers_what_single_frames_miss():
    # queries 0..3 ↔ reference 1..4; query 3's single best is frame 0 (the distractor)
    D = _straight_route(4, 6, [1, 2, 3, 4], (3, 0))
    truth = np.roll(ground_truth_by_order(4, 6, 0), 1, axis=1)
    assert best_matches(-D)[0].tolist() == [1, 2, 3, 0]
    S, _ = sequence_scores(D, length=3, speeds=[1.0])
    # line ending at (3, 4): (3,4) (2,3) (1,2) → mean −1; at (3, 0): −2.5 and two points left of the
    # reference (0 each) → −2.5/3; query 0's line has one point inside: (−1 + 0 + 0)/3
    assert S[3, 4] == pytest.approx(1.0)
    assert S[3, 0] == pytest.approx(2.5 / 3)
    assert S[0, 1] == pytest.approx(1 / 3)
    assert best_matches(S)[0].tolist() == [1, 2, 3, 4]
    assert recall_at_k(-D, truth, 1)[0] == 0.75 and recall_at_k(S, truth, 1)[0] == 1.0


def test_sequence_speed_two():
    # the reference moves 2 frames per query frame: truth (q, 2q); distractor (3, 1)
    D = _straight_route(4, 8, [0, 2, 4, 6], (3, 1))
    S1, _ = sequence_scores(D, length=3, speeds=[1.0])
    # speed 1 only: (3,6) (2,5) (1,4) → −1/3 loses to (3,1) (2,0) and one point outside → −2.5/3
    assert S1[3, 6] == pytest.approx(1 / 3) and S1[3, 1] == pytest.approx(2.5 / 3)
    assert best_matches(S1)[0][3] == 1
    S2, which = sequence_scores(D, length=3, speeds=[1.0, 2.0])
    # speed 2: (3,6) (2,4) (1,2) → −1
    assert S2[3, 6] == pytest.approx(1.0) and which[3, 6] == 1
    assert best_matches(S2)[0].tolist() == [0, 2, 4, 6]


def test_sequence_scores_against_a_loop():
    rng = np.random.default_rng(2)
    D = rng.normal(size=(9, 12))
    speeds = [0.5, 1.0, 1.5, -1.0]
    S, which = sequence_scores(D, length=4, speeds=speeds, outside=0.25)
    for q in range(9):
        for r in range(12):
            values = []
            for v in speeds:
                pts = []
                for t in range(4):
                    rr = r - int(np.floor(v * t + 0.5))
                    pts.append(D[q - t, rr] if q - t >= 0 and 0 <= rr < 12 else 0.25)
                values.append(np.mean(pts))
            assert S[q, r] == pytest.approx(-min(values))
            assert which[q, r] == int(np.argmin(values))


def test_sequence_matching_recovers_a_noisy_diagonal():
    # a true frame only 1.5 σ more familiar than noise: single frames find it for few queries,
    # lines of 20 for nearly all (the point of SeqSLAM)
    rng = np.random.default_rng(0)
    S = -(rng.normal(size=(200, 200)) + 5.0)
    S[np.arange(200), np.arange(200)] += 1.5
    truth = ground_truth_by_order(200, 200, 1)
    assert recall_at_k(S, truth, 1)[0] < 0.2
    assert recall_at_k(sequence_match_scores(S, 20)[0], truth, 1)[0] > 0.9


def test_sequence_length_one_is_the_single_frame_matrix():
    D = np.random.default_rng(4).random((5, 7))
    np.testing.assert_allclose(sequence_scores(D, 1, [1.0])[0], -D)


@pytest.mark.parametrize("call, param", [
    (lambda: recall_at_k(HAND_SCORES, HAND_TRUTH, 0), "top_k"),
    (lambda: recall_at_k(HAND_SCORES, HAND_TRUTH[:2], 1), "ground_truth"),
    (lambda: recall_at_k(np.zeros((0, 3)), np.zeros((0, 3), bool), 1), "scores"),
    (lambda: recall_at_k(np.array([[np.nan]]), np.ones((1, 1), bool), 1), "scores"),
    (lambda: sequence_scores(np.ones((2, 2)), 0), "length"),
    (lambda: sequence_scores(np.ones((2, 2)), 2, []), "speeds"),
    (lambda: local_contrast_normalise(np.ones((2, 2)), 0), "radius"),
    (lambda: ground_truth_by_pose([[0, 0]], [[0, 0]], -1), "tolerance_m"),
    (lambda: ground_truth_by_order(2, 2, -1), "tolerance_frames"),
])
def test_bad_arguments_name_the_parameter(call, param):
    with pytest.raises(ParameterError) as err:
        call()
    assert err.value.param == param


def test_stored_top_matches_hand_worked():
    from famcli.analysis.route import stored_score_matrix, stored_top_matches
    from famcli.memory.infomax import Infomax
    from famcli.memory.perfect import PerfectMemory

    memory = PerfectMemory().fit(np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]], dtype=np.float32))
    query = np.array([[0.9, 0.0], [3.0, 1.0]], dtype=np.float32)
    # SSDs: [0.81, 0.01, 4.41] and [10, 5, 1]
    np.testing.assert_allclose(stored_score_matrix(memory, query), [[-0.81, -0.01, -4.41], [-10, -5, -1]], rtol=1e-6)
    index, familiarity = stored_top_matches(memory, query, 2)
    assert index.tolist() == [[1, 0], [2, 1]]
    np.testing.assert_allclose(familiarity, [[-0.01, -0.81], [-1.0, -5.0]], rtol=1e-6)
    with pytest.raises(ParameterError) as err:
        stored_score_matrix(Infomax(n_novelty=2, epochs=1).fit(query), query)
    assert err.value.param == "memory"


# -- edges the mutation run found unguarded (docs/testing.md) ----------------------

def _ranked(row):
    """Reference ranking: indices by decreasing score, the lower index first on ties."""
    return sorted(range(len(row)), key=lambda r: (-row[r], r))


def test_top_matches_rank_ties_by_index_in_long_rows():
    # 40 scores on three levels: numpy's default (unstable) sort reorders ties in rows this long
    row = [float(v) for v in np.random.default_rng(5).integers(0, 3, 40)]
    index, score = top_matches([row, row[::-1]], 40)
    assert index.tolist() == [_ranked(row), _ranked(row[::-1])]
    np.testing.assert_array_equal(score[0], sorted(row, reverse=True))


def test_top_k_and_tolerance_bounds_are_inclusive():
    S = np.array([[0.2, 0.9, 0.4]])
    assert top_matches(S, 1)[0].tolist() == [[1]]
    np.testing.assert_allclose(chance_recall_at_k(np.array([[True, False, False]]), 1), [1 / 3])
    for bad in (0, 1.5):
        for call in (lambda: top_matches(S, bad), lambda: chance_recall_at_k(S > 0.5, bad)):
            with pytest.raises(ParameterError) as err:
                call()
            assert err.value.param == "top_k"
    # tolerance 0: only the coincident reference frame
    assert ground_truth_by_pose([[1.0, 2.0]], [[1.0, 2.0], [1.0, 2.001]], 0.0).tolist() == [[True, False]]


def test_one_reference_frame_is_a_matrix():
    S = np.array([[0.3], [0.1], [0.7]])
    assert top_matches(S, 2)[0].tolist() == [[0], [0], [0]]
    # a window of one value: σ undefined, the normalised difference 0
    assert local_contrast_normalise(S, radius=2).tolist() == [[0.0], [0.0], [0.0]]


def test_unsigned_scores_and_positions_are_numbers_not_wrapping_integers():
    # uint8 arrays (counts, grid cells): −S or Q − R in uint8 would wrap around
    votes = np.array([[1, 7, 3], [9, 0, 2]], dtype=np.uint8)
    assert top_matches(votes, 3)[0].tolist() == [[1, 2, 0], [0, 2, 1]]
    cells = np.array([[0, 0], [3, 4]], dtype=np.uint8)
    # distances (0,0)→ (3,4), (0,1), (16,0): 5, 1, 16; (3,4)→ 0, √18 = 4.24, √185 = 13.6 (16² wraps to 0 in uint8)
    truth = ground_truth_by_pose(cells, np.array([[3, 4], [0, 1], [16, 0]], dtype=np.uint8), 4.5)
    assert truth.tolist() == [[False, True, False], [True, True, False]]


def test_nonzero_ground_truth_counts_as_true():
    # a truth matrix of 0/2 means the same as 0/1 (any non-zero is a true frame)
    scores = np.array([[0.9, 0.1, 0.2], [0.1, 0.8, 0.3], [0.6, 0.2, 0.1]])
    truth = np.array([[2, 0, 0], [0, 0, 2], [0, 2, 2]])
    pr = precision_recall(scores, truth)
    # best matches by confidence: 0.9 right, 0.8 wrong, 0.6 wrong; 3 positives
    np.testing.assert_allclose(pr.precision, [1, 1 / 2, 1 / 3])
    np.testing.assert_allclose(pr.recall, [1 / 3, 1 / 3, 1 / 3])
    # one true frame of 3 in rows 0, 1; two in row 2: chance of a hit with one pick 1/3, 1/3, 2/3
    np.testing.assert_allclose(chance_recall_at_k(truth, 1), [4 / 9])


def test_chance_recall_leaves_out_queries_without_a_true_frame():
    truth = np.array([[True, False, False, False], [False, False, False, False]])
    np.testing.assert_allclose(chance_recall_at_k(truth, 2), [1 / 4, 2 / 4])


def test_precision_recall_first_match_wrong_and_ties_below_the_top():
    # confidences 0.9 (a query without a true frame), 0.5 and 0.5 (one right, one wrong: one
    # threshold), 0.3 (right); 3 positives
    scores = np.array([[0.9, 0.0], [0.5, 0.0], [0.0, 0.5], [0.3, 0.0]])
    truth = np.array([[False, False], [True, False], [True, False], [True, False]])
    pr = precision_recall(scores, truth)
    np.testing.assert_allclose(pr.threshold, [0.9, 0.5, 0.3])
    np.testing.assert_allclose(pr.precision, [0 / 1, 1 / 3, 2 / 4])
    np.testing.assert_allclose(pr.recall, [0 / 3, 1 / 3, 2 / 3])
    # F1 = 0 at the first point (no true positive), 2·(1/3)(1/3)/(2/3) = 1/3, 2·(1/2)(2/3)/(7/6) = 4/7
    assert pr.f1_max == pytest.approx(4 / 7)
    assert pr.auc == pytest.approx(1 / 3 * 1 / 3 + 1 / 3 * 1 / 2)


def test_precision_recall_one_positive_query():
    scores = np.array([[0.9, 0.1], [0.2, 0.4]])
    truth = np.array([[True, False], [False, False]])  # only query 0 has a true frame, matched first
    pr = precision_recall(scores, truth)
    assert pr.n_positive == 1
    np.testing.assert_allclose(pr.recall, [1.0, 1.0])
    np.testing.assert_allclose(pr.precision, [1.0, 0.5])
    assert pr.auc == pytest.approx(1.0) and pr.f1_max == pytest.approx(1.0)


def test_f1_is_best_at_a_single_true_positive():
    # 0.9 wrong, 0.8 right, 0.7 wrong; 3 positives: F1 = 0, 2·(1/2)(1/3)/(5/6) = 0.4, 1/3
    scores = np.array([[0.9, 0.0], [0.8, 0.0], [0.7, 0.0]])
    truth = np.array([[False, True], [True, False], [False, True]])
    assert precision_recall(scores, truth).f1_max == pytest.approx(0.4)


def _lcn_loop(D, radius):
    out = np.zeros_like(D, dtype=np.float64)
    for q in range(D.shape[0]):
        for r in range(D.shape[1]):
            w = [float(v) for v in D[q, max(0, r - radius): r + radius + 1]]
            m = sum(w) / len(w)
            if len(set(w)) == 1:  # a flat window (or a single value): σ = 0, defined to give 0
                continue
            sd = (sum((v - m) ** 2 for v in w) / (len(w) - 1)) ** 0.5
            out[q, r] = (float(D[q, r]) - m) / sd
    return out


def test_local_contrast_normalise_is_accurate_far_from_zero_and_at_any_scale():
    x = np.random.default_rng(6).normal(size=16)
    expected = _lcn_loop(x[None, :], 3)[0]
    # rows at levels ±1e8 (cancellation if the row's own mean is not taken out first) and scaled by
    # 1e6, 1, 1e-10 (a flatness bound not relative to each row's own size would zero the small ones)
    D = np.stack([x + 1e8, x - 1e8, 1e6 * x, x, 1e-10 * x])
    out = local_contrast_normalise(D, radius=3)
    for row in out:
        np.testing.assert_allclose(row, expected, rtol=1e-6, atol=1e-7)


def test_local_contrast_normalise_flat_windows_are_zero():
    # constant rows at levels that are not binary fractions (the row mean and the window sums round):
    # exactly 0, as a window with σ = 0 is defined to give
    levels = [0.1, 0.3, 1 / 3, 1e-7, 123.456, np.pi, -2.7]
    D = np.array(levels)[:, None] * np.ones((1, 17))
    assert local_contrast_normalise(D, radius=5).tolist() == [[0.0] * 17] * len(levels)
    assert local_contrast_normalise(np.zeros((2, 5)), 1).tolist() == [[0.0] * 5] * 2
    # a run of 13 equal values inside a varied row: the three windows (radius 5) inside it are flat.
    # The window sums come from cumulative sums, so their σ and mean are rounding noise: here
    # (seed 0) a variance below 0 and a mean off by 1e-17, which must still give exactly 0 ...
    rng = np.random.default_rng(0)
    row = np.r_[rng.normal(size=6), np.full(13, 0.3), rng.normal(size=6)]
    out = local_contrast_normalise(row[None, :], radius=5)[0]
    expected = _lcn_loop(row[None, :], 5)[0]
    assert out[11:14].tolist() == [0.0, 0.0, 0.0] and expected[11:14].tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(out, expected, rtol=1e-7, atol=1e-9)
    # ... but σ's rounding noise can also exceed the flatness bound (1e-9 of the row's largest
    # value): here (seed 7) a flat window gives 8e-9, not 0 — within 1e-6 of the definition
    rng = np.random.default_rng(7)
    row = np.r_[rng.normal(size=6) + 2.5, np.full(13, 2.5), rng.normal(size=6) + 2.5]
    np.testing.assert_allclose(local_contrast_normalise(row[None, :], radius=5)[0], _lcn_loop(row[None, :], 5)[0],
                               rtol=1e-7, atol=1e-6)


def test_bad_differences_name_their_parameter():
    bad = np.array([[1.0, np.nan], [0.0, 1.0]])
    for call in (lambda: local_contrast_normalise(bad), lambda: sequence_scores(bad, 2)):
        with pytest.raises(ParameterError) as err:
            call()
        assert err.value.param == "differences"
    with pytest.raises(ParameterError) as err:
        ground_truth_by_pose([[0.0, 0.0]], [[np.nan, 0.0]], 1.0)  # only the reference is bad
    assert err.value.param == "positions"


def test_sequence_match_scores_use_their_speeds_and_radius():
    rng = np.random.default_rng(8)
    S = rng.normal(size=(6, 14))
    speeds = [0.5, 2.0]
    seq, which = sequence_match_scores(S, 3, speeds=speeds, radius=2)
    D = _lcn_loop(-S, 2)
    for q in range(6):
        for r in range(14):
            values = []
            for v in speeds:
                pts = [D[q - t, r - int(np.floor(v * t + 0.5))] if q - t >= 0 and 0 <= r - int(np.floor(v * t + 0.5)) < 14
                       else 0.0 for t in range(3)]
                values.append(sum(pts) / 3)
            assert seq[q, r] == pytest.approx(-min(values), abs=1e-9)
            assert np.asarray(speeds)[which[q, r]] == speeds[int(np.argmin(values))]  # an index into the speeds


# -- issue 17, second pass: the survivors of the full mutmut run on 1a4361e ------------------------

def test_local_contrast_normalise_of_a_flat_row_warns_nothing():
    import warnings

    D = np.array([[2.0, 2.0, 2.0, 2.0], [0.0, 1.0, 0.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a flat window is 0 by definition, not 0 / 0 masked afterwards
        got = local_contrast_normalise(D, radius=1)
    assert got[0].tolist() == [0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(got[1], _lcn_loop(D, 1)[1], rtol=1e-12)


def test_sequence_match_scores_of_tiny_familiarities():
    # familiarities of order 1e-12: minus them, not one minus them (1 − S would look flat to 1e-9 of its level)
    S = 1e-12 * np.random.default_rng(3).normal(size=(3, 9))
    seq, _ = sequence_match_scores(S, 1, speeds=[1.0], radius=2)
    np.testing.assert_allclose(seq, -_lcn_loop(-S, 2), rtol=1e-6, atol=1e-9)


def test_evaluate_route_reports_recall_up_to_k_10_by_default(tmp_path):
    from famcli.analysis.route import evaluate_route
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter
    from famcli.model import ModelSpec, build_model

    rng = np.random.default_rng(1)
    images = [rng.integers(0, 256, (3, 4, 3), dtype=np.uint8) for _ in range(3)]
    for name in ("ref", "qry"):
        with DatasetWriter(tmp_path / name, camera=Camera(4, 3, 90.0)) as w:
            for k, img in enumerate(images):
                w.add(img, sequence="r", x=float(k), y=0.0)
    ref_ds, qry_ds = Dataset.read(tmp_path / "ref"), Dataset.read(tmp_path / "qry")
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (4, 3)}))
    res = evaluate_route(ref_ds, qry_ds, {"raw": model}, ground_truth_by_order(3, 3, 0), progress=False)
    # the query is the reference again: every first match right, recall 1 at every k = 1 … 10;
    # chance with one true frame of 3: k / 3, capped at 1
    np.testing.assert_array_equal(res.single["raw"].recall_at_k, np.ones(10))
    np.testing.assert_allclose(res.chance_recall_at_k, [1 / 3, 2 / 3] + [1.0] * 8)
