"""famcli.analysis.route against hand-worked score matrices and brute-force references."""

from __future__ import annotations

import numpy as np
import pytest

from famcli.analysis.route import (
    best_matches, chance_recall_at_k, ground_truth_by_order, ground_truth_by_pose, local_contrast_normalise,
    precision_recall, recall_at_k, top_matches, sequence_match_scores, sequence_scores,
)
from famcli.errors import ParameterError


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
