/* vertical edges (thesis 5-2-2): the greyscale window resized to ${VW}x${VH}, its 3x3 Sobel x-derivative
 * Gx = [-1 0 1; -2 0 2; -1 0 1] (cv2.Sobel(dx=1, dy=0, ksize=3), the border reflected as OpenCV's
 * BORDER_REFLECT_101: the first and last columns give 0), e[c] = sum over rows of |Gx[r][c]| (exact
 * integers), ${normalise_note}. */
#define ZSCORE ${zscore}

static int reflect101(int i, int n)
{
    if (n == 1) return 0;
    if (i < 0) return -i;
    if (i >= n) return 2 * n - 2 - i;
    return i;
}

static int encode_prepared(void *work, int width, int height, int x0, int ww, float *vector)
{
    const unsigned char *small;
    int r, c;
    double total = 0.0;
    if (ww < VW || height < VH) return ${P_UP}_ERR_SIZE; /* INTER_AREA only shrinks */
    small = window_small(work, width, height, x0, ww);
    for (c = 0; c < VW; c++) {
        int cl = reflect101(c - 1, VW), cr = reflect101(c + 1, VW);
        double e = 0.0;
        for (r = 0; r < VH; r++) {
            const unsigned char *up = small + (size_t)reflect101(r - 1, VH) * VW, *mid = small + (size_t)r * VW,
                                *down = small + (size_t)reflect101(r + 1, VH) * VW;
            int gx = (up[cr] - up[cl]) + 2 * (mid[cr] - mid[cl]) + (down[cr] - down[cl]);
            e += gx < 0 ? -gx : gx;
        }
        vector[c] = (float)e;
        total += vector[c];
    }
#if ZSCORE
    {
        double mean = 0.0, var = 0.0, sd;
        for (c = 0; c < VW; c++) mean += vector[c];
        mean /= VW;
        for (c = 0; c < VW; c++) var += ((double)vector[c] - mean) * ((double)vector[c] - mean);
        sd = sqrt(var / VW);
        if (!(sd > 0.0)) sd = 1.0; /* no edges: the centred zeros stay zeros */
        for (c = 0; c < VW; c++) vector[c] = (float)(((double)vector[c] - mean) / sd);
    }
    (void)total;
#else
    {
        float t = (float)total; /* float32 division, as numpy's */
        for (c = 0; c < VW; c++) vector[c] = t > 0.0f ? vector[c] / t : 0.0f;
    }
#endif
    return 0;
}
