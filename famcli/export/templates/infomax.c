/* Infomax: inputs standardised, x' = (x - ${offset}) / ${scale}; h = W x' over ${n_units} novelty units;
 * familiarity = -sum_i |h_i| (thesis eqs. 2-4), in double. */
double ${P}_familiarity(const float *vector)
{
    double total = 0.0;
    int i, j;
    for (i = 0; i < ${P_UP}_N_UNITS; i++) {
        double h = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++)
            h += WEIGHT(i, j) * (((double)vector[j] - INFOMAX_OFFSET) / INFOMAX_SCALE);
        total += fabs(h);
    }
    return 0.0 - total;
}
