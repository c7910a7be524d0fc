/* raw pixels: the greyscale window resized to ${VW}x${VH}, divided by 255${zscore_note}. */
#define ZSCORE ${zscore}

static int encode_prepared(void *work, int width, int height, int x0, int ww, float *vector)
{
    const unsigned char *small;
    int i;
    if (ww < VW || height < VH) return ${P_UP}_ERR_SIZE; /* INTER_AREA only shrinks */
    small = window_small(work, width, height, x0, ww);
    for (i = 0; i < VW * VH; i++) vector[i] = (float)small[i] / 255.0f;
#if ZSCORE
    {
        double mean = 0.0, var = 0.0, sd;
        for (i = 0; i < VW * VH; i++) mean += vector[i];
        mean /= VW * VH;
        for (i = 0; i < VW * VH; i++) var += ((double)vector[i] - mean) * ((double)vector[i] - mean);
        sd = sqrt(var / (VW * VH));
        if (!(sd > 0.0)) sd = 1.0; /* a constant image: the centred zeros stay zeros */
        for (i = 0; i < VW * VH; i++) vector[i] = (float)(((double)vector[i] - mean) / sd);
    }
#endif
    return 0;
}
