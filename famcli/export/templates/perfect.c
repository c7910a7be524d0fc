/* perfect memory: familiarity = -min_i SSD(x, v_i) over the ${n_stored} stored views (thesis eq. 1), in double.
 * A view's sum stops once it reaches the best so far: its squares only add, so it cannot win (the
 * minimum, and so the result, is the one the full sums give). */
double ${P}_familiarity(const float *vector)
{
    double best = HUGE_VAL;
    int i, j;
    for (i = 0; i < ${P_UP}_N_STORED; i++) {
        double ssd = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN && ssd < best; j++) {
            double d = (double)vector[j] - STORED(i, j);
            ssd += d * d;
        }
        if (ssd < best) best = ssd;
    }
    return 0.0 - best;
}
