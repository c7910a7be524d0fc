/* ${P}_model.c: a famcli familiarity model as dependency-free C99 (written by famcli export c).
 *
${provenance}
 *
 * Every number below comes from the model's files; every step is the one famcli's Python takes,
 * in the same arithmetic where the result could otherwise differ by a rounding (greyscale and
 * area-averaging resize as OpenCV computes them for uint8 images, float32 vectors, float64 sums).
 * Compile with the C standard library only: cc -O2 -c ${P}_model.c (link with -lm); any of -std=c99,
 * gnu99, c11, gnu11, -O2, -O3, -march=native, -mcpu=cortex-a9 -mfpu=neon or aarch64 gives the same
 * decisions, to the last bit of every familiarity.
 */
/* Exact under every build: a fused multiply-add (which GCC forms under -std=gnu99/gnu11 on FMA
 * targets) would round the resize and the float64 sums differently from OpenCV and from another
 * build, so contraction is switched off here; builds that cannot promise IEEE single and double
 * arithmetic are refused. */
#if defined(__FAST_MATH__)
#error "famcli's exported model needs IEEE arithmetic: compile it without -ffast-math (or -Ofast)"
#endif
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#else
#pragma STDC FP_CONTRACT OFF
#endif
#include <float.h>
#if defined(FLT_EVAL_METHOD) && (FLT_EVAL_METHOD == 1 || FLT_EVAL_METHOD == 2)
#error "famcli's exported model needs float and double evaluated at their own precision (x87: build with -msse2 -mfpmath=sse)"
#endif
#include "${P}_model.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#define ALIGN8(n) (((size_t)(n) + 7u) & ~(size_t)7u)
/* windows encoded and scored together: each block of the memory is read once per chunk */
#define CHUNK 8

/* Four float32 lanes. With GCC or clang a vector type (SSE on x86, NEON on aarch64; elementwise IEEE
 * operations, so exactly the plain loop's results); elsewhere a struct of four the same code runs on. */
#if defined(__GNUC__) || defined(__clang__)
#define MAYBE_UNUSED __attribute__((unused)) /* each model uses some of these helpers */
#else
#define MAYBE_UNUSED
#endif
#if (defined(__GNUC__) || defined(__clang__)) && !defined(FAMCLI_PLAIN_C)
typedef float f4 __attribute__((vector_size(16)));
static MAYBE_UNUSED f4 f4_load(const float *p) { f4 v; memcpy(&v, p, sizeof v); return v; }
static MAYBE_UNUSED f4 f4_load_u8(const unsigned char *p) { f4 v = {(float)p[0], (float)p[1], (float)p[2], (float)p[3]}; return v; }
static MAYBE_UNUSED f4 f4_set(float x) { f4 v = {x, x, x, x}; return v; }
static MAYBE_UNUSED void f4_store(float *p, f4 v) { memcpy(p, &v, sizeof v); }
#define F4_ADD(a, b) ((a) + (b))
#define F4_SUB(a, b) ((a) - (b))
#define F4_MUL(a, b) ((a) * (b))
#else
typedef struct { float v[4]; } f4;
static MAYBE_UNUSED f4 f4_load(const float *p) { f4 r; memcpy(r.v, p, sizeof r.v); return r; }
static MAYBE_UNUSED f4 f4_load_u8(const unsigned char *p) { f4 r; int l; for (l = 0; l < 4; l++) r.v[l] = (float)p[l]; return r; }
static MAYBE_UNUSED f4 f4_set(float x) { f4 r; r.v[0] = r.v[1] = r.v[2] = r.v[3] = x; return r; }
static MAYBE_UNUSED void f4_store(float *p, f4 v) { memcpy(p, v.v, sizeof v.v); }
static MAYBE_UNUSED f4 f4_op(f4 a, f4 b, int op)
{
    int l;
    for (l = 0; l < 4; l++) a.v[l] = op == 0 ? a.v[l] + b.v[l] : op == 1 ? a.v[l] - b.v[l] : a.v[l] * b.v[l];
    return a;
}
#define F4_ADD(a, b) f4_op((a), (b), 0)
#define F4_SUB(a, b) f4_op((a), (b), 1)
#define F4_MUL(a, b) f4_op((a), (b), 2)
#endif

/* Sixteen float32 dot products of two vectors x, y (len values) with columns [0, 16) of a value-major array
 * (value j of every column at m + j * stride): four lanes of four columns, each sum in value order, and every
 * value of m read once for both vectors. The perfect memory's ranking and the Infomax units share it. */
static MAYBE_UNUSED void dot16_pair(const float *m, size_t stride, int len, const float *x, const float *y,
                                    float *sx, float *sy)
{
    f4 a0 = f4_set(0.0f), a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
    int j;
    for (j = 0; j < len; j++, m += stride) {
        f4 xj = f4_set(x[j]), yj = f4_set(y[j]), v0 = f4_load(m), v1 = f4_load(m + 4), v2 = f4_load(m + 8),
           v3 = f4_load(m + 12);
        a0 = F4_ADD(a0, F4_MUL(xj, v0));
        a1 = F4_ADD(a1, F4_MUL(xj, v1));
        a2 = F4_ADD(a2, F4_MUL(xj, v2));
        a3 = F4_ADD(a3, F4_MUL(xj, v3));
        b0 = F4_ADD(b0, F4_MUL(yj, v0));
        b1 = F4_ADD(b1, F4_MUL(yj, v1));
        b2 = F4_ADD(b2, F4_MUL(yj, v2));
        b3 = F4_ADD(b3, F4_MUL(yj, v3));
    }
    f4_store(sx, a0); f4_store(sx + 4, a1); f4_store(sx + 8, a2); f4_store(sx + 12, a3);
    f4_store(sy, b0); f4_store(sy + 4, b1); f4_store(sy + 8, b2); f4_store(sy + 12, b3);
}

static const double PI_ = 3.14159265358979323846;

/* ---- the model's data ----------------------------------------------------------------------- */
${data}
/* ---- the crop: fractions x0 = P0/Q0, x1 = P1/Q1 (exact rationals) ---------------------------- */
/* c0 = ceil(x0 w - 1/2), c1 = w - ceil((1 - x1) w - 1/2): each edge to the nearest column boundary
 * from its own side, an exact half outwards (famcli.features.crop). */
static const long long CROP_P0 = ${crop_p0}, CROP_Q0 = ${crop_q0}, CROP_P1 = ${crop_p1}, CROP_Q1 = ${crop_q1};

static long long ceil_div(long long a, long long b) /* b > 0 */
{
    return a >= 0 ? (a + b - 1) / b : -((-a) / b);
}

int ${P}_crop_bounds(int width, int *c0, int *c1)
{
    long long w = width, a, b;
    if (c0 == NULL || c1 == NULL) return ${P_UP}_ERR_ARGUMENT;
    if (width < 1) return ${P_UP}_ERR_SIZE;
    a = ceil_div(2 * CROP_P0 * w - CROP_Q0, 2 * CROP_Q0);
    b = w - ceil_div(2 * (CROP_Q1 - CROP_P1) * w - CROP_Q1, 2 * CROP_Q1);
    if (b <= a) return ${P_UP}_ERR_SIZE;
    *c0 = (int)a;
    *c1 = (int)b;
    return 0;
}

/* ---- the representation ---------------------------------------------------------------------- */
${representation_code}
/* ---- the memory ------------------------------------------------------------------------------ */
${memory_code}
/* ---- the public functions -------------------------------------------------------------------- */

/* Work buffer after the representation's: every window's float32 familiarity and its error bound, then
 * the memory's scratch. */
static size_t off_windows(int w, int h) { return off_rep_end(w, h); }
static size_t off_chunk(int w, int h) { return off_windows(w, h) + ALIGN8(2 * ((size_t)w + 1) * sizeof(double)); }
static size_t off_scratch(int w, int h) { return off_chunk(w, h) + ALIGN8((size_t)CHUNK * ${P_UP}_VECTOR_LEN * sizeof(float)); }

static int frame_too_large(int width, int height)
{
    return width > ${P_UP}_MAX_FRAME_SIDE || height > ${P_UP}_MAX_FRAME_SIDE ||
           (long long)width * (long long)height > ${P_UP}_MAX_FRAME_PIXELS;
}

int ${P}_encode_window(const unsigned char *pixels, int width, int height, int channels, int x0,
                       int window_width, float *vector, void *work)
{
    int err;
    if (pixels == NULL || vector == NULL || work == NULL) return ${P_UP}_ERR_ARGUMENT;
    if (width < 1 || height < 1 || x0 < 0 || window_width < 1 || x0 > width - window_width) return ${P_UP}_ERR_SIZE;
    if (frame_too_large(width, height)) return ${P_UP}_ERR_SIZE;
    err = prepare_frame(pixels, width, height, channels, work);
    if (err) return err;
    return encode_prepared(work, width, height, x0, window_width, vector);
}

int ${P}_encode(const unsigned char *pixels, int width, int height, int channels, float *vector, void *work)
{
    return ${P}_encode_window(pixels, width, height, channels, 0, width, vector, work);
}

int ${P}_window_count(int width, int step_px)
{
    int c0, c1, err;
    if (step_px < 1) return ${P_UP}_ERR_ARGUMENT;
    if (width > ${P_UP}_MAX_FRAME_SIDE) return ${P_UP}_ERR_SIZE;
    err = ${P}_crop_bounds(width, &c0, &c1);
    if (err) return err;
    /* windows at c0 + k step for every k keeping them inside: k from -(c0 / step) to (width - c1) / step */
    return (width - c1) / step_px + c0 / step_px + 1;
}

static double column_yaw_deg(double column, double cx, double focal_px)
{
    return atan2(cx - column, focal_px) * (180.0 / PI_);
}

int ${P}_window_step(const unsigned char *pixels, int width, int height, int channels, double hfov_deg,
                     int step_px, ${P}_decision *decision, double *candidates, void *work)
{
    int c0, c1, ww, k, k_lo, k_hi, n, err, best = -1;
    double focal_px, cx, yaw_stored, best_f = 0.0, best_yaw = 0.0, best_lo = -HUGE_VAL;
    double *scores, *errors;
    float *vector;
    void *scratch;
    if (pixels == NULL || decision == NULL || work == NULL || step_px < 1) return ${P_UP}_ERR_ARGUMENT;
    if (!(hfov_deg > 0.0 && hfov_deg < 180.0)) return ${P_UP}_ERR_ARGUMENT;
    err = ${P}_crop_bounds(width, &c0, &c1);
    if (err) return err;
    if (height < 1 || frame_too_large(width, height)) return ${P_UP}_ERR_SIZE;
    ww = c1 - c0;
    err = prepare_frame(pixels, width, height, channels, work);
    if (err) return err;
    vector = work_vector(work, width, height);
    scores = (double *)((unsigned char *)work + off_windows(width, height));
    scratch = (unsigned char *)work + off_scratch(width, height);
    focal_px = (width / 2.0) / tan(hfov_deg * (PI_ / 180.0) / 2.0);
    cx = (width - 1) / 2.0;
    yaw_stored = column_yaw_deg(c0 + (ww - 1) / 2.0, cx, focal_px);
    k_lo = -(c0 / step_px);
    k_hi = (width - ww - c0) / step_px;
    n = k_hi - k_lo + 1;
    errors = scores + n;
    prepare_windows(work, width, height, c0 + step_px * k_lo, step_px, n, ww); /* work the windows share */
    /* every window scored fast, CHUNK at a time, with how far its exact familiarity can be from that score */
    for (k = 0; k < n; k += CHUNK) {
        float *chunk = (float *)((unsigned char *)work + off_chunk(width, height));
        int c, count = n - k < CHUNK ? n - k : CHUNK;
        for (c = 0; c < count; c++) {
            err = encode_prepared(work, width, height, c0 + step_px * (k + c + k_lo), ww,
                                  chunk + (size_t)c * ${P_UP}_VECTOR_LEN);
            if (err) return err;
        }
        fast_familiarities(chunk, count, scratch, scores + k, errors + k);
        for (c = 0; c < count; c++)
            if (scores[k + c] - errors[k + c] > best_lo) best_lo = scores[k + c] - errors[k + c];
    }
    /* the windows that can still be the most familiar, scored exactly where their score was not */
    for (k = 0; k < n; k++) {
        int start = c0 + step_px * (k + k_lo);
        double f = scores[k], yaw;
        if (f + errors[k] < best_lo) continue;
        if (errors[k] > 0.0) {
            err = encode_prepared(work, width, height, start, ww, vector);
            if (err) return err;
            f = scores[k] = exact_familiarity(vector, scratch);
        }
        yaw = column_yaw_deg(start + (ww - 1) / 2.0, cx, focal_px) - yaw_stored;
        /* the most familiar; among equals the smallest turn, then the leftmost (famcli's tie rule) */
        if (best < 0 || f > best_f || (f == best_f && (fabs(yaw) < fabs(best_yaw) ||
                                                         (fabs(yaw) == fabs(best_yaw) && yaw < best_yaw)))) {
            best = start;
            best_f = f;
            best_yaw = yaw;
        }
    }
    if (candidates != NULL)
        for (k = 0; k < n; k++) candidates[k] = scores[k];
    decision->window_start = best;
    decision->window_width = ww;
    decision->n_windows = n;
    decision->yaw_deg = best_yaw;
    decision->familiarity = best_f;
    return 0;
}
