/* C reference of one film evaluation (ringpack.film.evaluate), for the speed bound of
 * docs/benchmarks.md ("the C bound") and for tests/perf/test_c_reference.py.
 *
 * The same arithmetic as the numba kernels, operation for operation and in the same
 * order (face coefficients and cumulative sums, span search, load pass, inlet
 * derivatives, asperity load), so that compiled with -O2 -ffp-contract=off (no fused
 * multiply-add, as numba compiles without fastmath) it gives bit-identical results.
 * Layouts (par, face, cum, res) and constants are those of ringpack.reynolds and
 * ringpack.film; the Greenwood-Tripp tables come from ringpack.contact at run time.
 *
 * Built at test or benchmark time by tests/perf/cref.py with the system's gcc; never
 * committed as a binary.
 */
#include <math.h>
#include <stddef.h>

#if defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define HAVE_CALLGRIND 1
#endif
#endif

/* par */
enum { L0, KIND, RADIUS, XH0, REV, SIGMA, VR, FLOWF, ETA, USPEED, SV0, SV1, P_LEAD, P_TRAIL, P_CAV,
       P_SAT, BC, E_COMP, EBS, SOB, NX, MU_S, TAU0, H_FLOOR, H_CEIL, H_LIN, JUMP_OK, NPAR };
/* face rows, cum rows, res rows */
enum { F_S, F_H, F_G, F_C, F_E, F_DG, F_DC, F_DE, F_PASP, F_DPASP, F_FFWD, F_FREV, NFACE };
enum { C_B, C_E, C_A };
enum { R_W, R_DW, R_A, R_B, R_QA, R_QB, R_PMAX, R_REGIME, R_WOIL, R_WASP, R_DWASP, R_DQ, R_DWA, R_DQA,
       NRES };
enum { MODE_FLOODED = 0, MODE_INLET = 2, MODE_EMPTY = 3 };
enum { HALF_SOMMERFELD = 0, REYNOLDS = 1, OPEN_END = 2 };
enum { REGIME_FULL = 0, REGIME_RUPTURE = 1, REGIME_EMPTY = 2 };

#define H_MIN_X 0.5
#define H_SWITCH_S 5.0
#define H_GAP_EXACT 8.0
#define H_CONTACT_ZERO 6.0
#define H_CONT 0.5
#define H_TABLE_MIN (-3.0)
#define H_TABLE_MAX 10.0
#define H_TABLE_STEP 0.01
#define MAX_BISECT 200

static const double *LN_F52, *DLN_F52;
static long N_TABLE;

/* Greenwood-Tripp tables (ln F_5/2 and its slope on H = -3 .. 10, step 0.01), from
 * ringpack.contact; must be set before the first evaluation. */
void film_set_tables(const double *ln_f52, const double *dln_f52, long n)
{
    LN_F52 = ln_f52;
    DLN_F52 = dln_f52;
    N_TABLE = n;
}

/* callgrind markers for instruction counts of a region (no-ops outside valgrind) */
void cg_zero(void)
{
#ifdef HAVE_CALLGRIND
    CALLGRIND_ZERO_STATS;
#endif
}

void cg_dump(const char *name)
{
#ifdef HAVE_CALLGRIND
    CALLGRIND_DUMP_STATS_AT(name);
#else
    (void)name;
#endif
}

static inline double fmax_py(double a, double b) { return b > a ? b : a; }  /* Python max(a, b) */
static inline double fmin_py(double a, double b) { return b < a ? b : a; }  /* Python min(a, b) */

/* ---- profile (ringpack.profile.profile_height) */
typedef struct {
    const double *tx, *tf;
    long n;
} Table;

static long segment(double x, const Table *t)
{
    /* np.searchsorted(tx, x, side="right") - 1, clipped to [0, n - 2] */
    long lo = 0, hi = t->n;
    while (lo < hi) {
        long mid = (lo + hi) / 2;
        if (t->tx[mid] <= x)
            lo = mid + 1;
        else
            hi = mid;
    }
    long i = lo - 1;
    if (i < 0)
        i = 0;
    if (i > t->n - 2)
        i = t->n - 2;
    return i;
}

static double profile_height(double x, int kind, double width, double radius, double xh0, const Table *t)
{
    if (kind == 2) {
        if (x <= t->tx[0])
            return t->tf[0];
        if (x >= t->tx[t->n - 1])
            return t->tf[t->n - 1];
        long i = segment(x, t);
        double w = (x - t->tx[i]) / (t->tx[i + 1] - t->tx[i]);
        return t->tf[i] + w * (t->tf[i + 1] - t->tf[i]);
    }
    double d = x - xh0 * width;
    if (kind == 1)
        return d * d / (2.0 * radius);
    return d * d / (radius + sqrt(fmax_py(radius * radius - d * d, 0.0)));
}

static double film_shape(double s, const double *par, const Table *t)
{
    double l0 = par[L0];
    double x = par[REV] > 0.5 ? l0 - s : s;
    if (x < 0.0)
        x = 0.0;
    else if (x > l0)
        x = l0;
    return profile_height(x, (int)par[KIND], l0, par[RADIUS], par[XH0], t);
}

/* ---- flow factors (ringpack.flowfactors) */
static double expected_gap(double H)
{
    if (H > H_GAP_EXACT)
        return H;
    return 0.5 * (H * (1.0 + erf(H / sqrt(2.0))) + sqrt(2.0 / M_PI) * exp(-0.5 * H * H));
}

static double phi_s(double H)
{
    if (H <= 0.0)
        return 0.0;
    if (H <= H_SWITCH_S)
        return 1.899 * pow(H, 0.98) * exp(-0.92 * H + 0.05 * H * H);
    return 1.126 * exp(-0.25 * H);
}

static double dphi_s_dH(double H)
{
    if (H <= 0.0)
        return 0.0;
    if (H <= H_SWITCH_S)
        return 1.899 * exp(-0.92 * H + 0.05 * H * H) * pow(H, 0.98) * (0.98 / H - 0.92 + 0.1 * H);
    return -0.25 * 1.126 * exp(-0.25 * H);
}

/* ---- cell coefficients (ringpack.reynolds) */
static inline void film_gap(double h, double sigma, double *g, double *dg, double *d2g)
{
    double hc = H_CONT * sigma;
    if (sigma <= 0.0 || h >= hc) {
        *g = h;
        *dg = 1.0;
        *d2g = 0.0;
        return;
    }
    double e = exp((h - hc) / hc);
    *g = hc * e;
    *dg = e;
    *d2g = e / hc;
}

typedef struct {
    double G, c, e, dG, dc, de;
} Cell;

static Cell cell_coefficients(double h, double hdot, const double *par)
{
    Cell r;
    double eta = par[ETA], u = par[USPEED], sigma = par[SIGMA];
    if (par[FLOWF] > 0.5 && sigma > 0.0) {
        double H = h / sigma;
        double ex = exp(-0.56 * fmax_py(H, H_MIN_X));
        double px = 1.0 - 0.90 * ex;
        double dpx = H >= H_MIN_X ? 0.90 * 0.56 * ex : 0.0;
        double g, dg, d2;
        film_gap(h, sigma, &g, &dg, &d2);
        r.G = px * g * g * g / (12.0 * eta);
        r.dG = (dpx / sigma * g * g * g + 3.0 * px * g * g * dg) / (12.0 * eta);
        double gap, dgap, d2gap;
        if (H > H_GAP_EXACT) {
            gap = h;
            dgap = 1.0;
            d2gap = 0.0;
        } else {
            double er = erf(H / sqrt(2.0));
            double ph = exp(-0.5 * H * H);
            gap = sigma * 0.5 * (H * (1.0 + er) + sqrt(2.0 / M_PI) * ph);
            dgap = 0.5 * (1.0 + er);
            d2gap = (1.0 / sqrt(2.0 * M_PI)) * ph / sigma;
        }
        double vr = par[VR];
        if (vr != 0.0) {
            r.c = 0.5 * u * (gap + sigma * vr * phi_s(H));
            r.dc = 0.5 * u * (dgap + vr * dphi_s_dH(H));
        } else {
            r.c = 0.5 * u * gap;
            r.dc = 0.5 * u * dgap;
        }
        r.e = hdot * dgap;
        r.de = par[SV1] * dgap + hdot * d2gap;
    } else {
        double g, dg, d2g;
        film_gap(h, sigma, &g, &dg, &d2g);
        r.G = g * g * g / (12.0 * eta);
        r.dG = 3.0 * g * g * dg / (12.0 * eta);
        r.c = 0.5 * u * g;
        r.dc = 0.5 * u * dg;
        r.e = hdot * dg;
        r.de = par[SV1] * dg + hdot * d2g;
    }
    return r;
}

static double couette_flux(double h, const double *par)
{
    double sigma = par[SIGMA], u = par[USPEED];
    if (par[FLOWF] > 0.5 && sigma > 0.0) {
        double H = h / sigma;
        double vr = par[VR];
        if (vr != 0.0)
            return 0.5 * u * (sigma * expected_gap(H) + sigma * vr * phi_s(H));
        return 0.5 * u * (sigma * expected_gap(H));
    }
    double g, dg, d2g;
    film_gap(h, sigma, &g, &dg, &d2g);
    return 0.5 * u * g;
}

/* ---- Greenwood-Tripp asperity pressure (ringpack.contact) */
static void hermite_exp_slope(double H, const double *y, const double *m, double *v, double *dv)
{
    if (!(H_TABLE_MIN <= H && H <= H_TABLE_MAX)) {
        if (H > H_TABLE_MAX) {
            *v = 0.0;
            *dv = 0.0;
        } else if (H < H_TABLE_MIN) {
            *v = exp(y[0] + m[0] * (H - H_TABLE_MIN));
            *dv = *v * m[0];
        } else {
            *v = NAN;
            *dv = NAN;
        }
        return;
    }
    double u = (H - H_TABLE_MIN) / H_TABLE_STEP;
    long i = (long)floor(u);
    if (i > N_TABLE - 2)
        i = N_TABLE - 2;
    double t = u - i;
    double s = 1.0 - t;
    double value = ((1.0 + 2.0 * t) * s * s * y[i] + t * s * s * H_TABLE_STEP * m[i]
                    + t * t * (3.0 - 2.0 * t) * y[i + 1] - t * t * s * H_TABLE_STEP * m[i + 1]);
    double slope = (6.0 * t * (t - 1.0) * (y[i] - y[i + 1]) / H_TABLE_STEP
                    + (1.0 - 4.0 * t + 3.0 * t * t) * m[i] + t * (3.0 * t - 2.0) * m[i + 1]);
    *v = exp(value);
    *dv = *v * slope;
}

static void asperity_pressure_slope(double H, double e_comp, double ebs, double sob, double *p, double *dp)
{
    double f, df;
    hermite_exp_slope(H, LN_F52, DLN_F52, &f, &df);
    double k = (16.0 * sqrt(2.0) / 15.0 * M_PI) * ebs * ebs * sqrt(sob) * e_comp;
    *p = k * f;
    *dp = k * df;
}

/* ---- the face grid (ringpack.facegrid) */
#define FACE(row, m) face[(size_t)(row) * (size_t)ncell + (size_t)(m)]
#define CUM(row, j) cum[(size_t)(row) * (size_t)nx + (size_t)(j)]

static void face_precompute(double h0, const double *par, double *face, double *cum)
{
    long nx = (long)par[NX], ncell = nx - 1;
    double ds = par[L0] / (nx - 1);
    double hdot = par[SV0] + par[SV1] * h0;
    double sigma = par[SIGMA];
    double cb = 0.0, ce = 0.0, ca = 0.0;
    CUM(C_B, 0) = 0.0;
    CUM(C_E, 0) = 0.0;
    CUM(C_A, 0) = 0.0;
    int frow = par[REV] > 0.5 ? F_FREV : F_FFWD;
    for (long m = 0; m < ncell; m++) {
        double s = (m + 0.5) * ds;
        double h = h0 + FACE(frow, m);
        Cell k = cell_coefficients(h, hdot, par);
        FACE(F_S, m) = s;
        FACE(F_H, m) = h;
        FACE(F_G, m) = k.G;
        FACE(F_C, m) = k.c;
        FACE(F_E, m) = k.e;
        FACE(F_DG, m) = k.dG;
        FACE(F_DC, m) = k.dc;
        FACE(F_DE, m) = k.de;
        if (sigma > 0.0 && par[E_COMP] > 0.0 && h < H_CONTACT_ZERO * sigma) {
            double H = h / sigma, pa, dpa;
            asperity_pressure_slope(H, par[E_COMP], par[EBS], par[SOB], &pa, &dpa);
            FACE(F_PASP, m) = pa;
            FACE(F_DPASP, m) = dpa / sigma;
        } else {
            FACE(F_PASP, m) = 0.0;
            FACE(F_DPASP, m) = 0.0;
        }
        ca += ds * (k.c + ce + 0.5 * k.e * ds) / k.G;
        cb += ds / k.G;
        ce += k.e * ds;
        CUM(C_B, m + 1) = cb;
        CUM(C_E, m + 1) = ce;
        CUM(C_A, m + 1) = ca;
    }
}

static long face_cell_of(double s, const double *par)
{
    long nx = (long)par[NX];
    double ds = par[L0] / (nx - 1);
    long m = (long)(s / ds);
    if (m < 0)
        m = 0;
    if (m > nx - 2)
        m = nx - 2;
    return m;
}

typedef struct {
    double d, G, c, e;
} Partial;

static Partial partial_cell(double s0, double s1, double h0, const double *par, const Table *t)
{
    Partial r;
    r.d = s1 - s0;
    double hdot = par[SV0] + par[SV1] * h0;
    double h = h0 + film_shape(0.5 * (s0 + s1), par, t);
    Cell k = cell_coefficients(h, hdot, par);
    r.G = k.G;
    r.c = k.c;
    r.e = k.e;
    return r;
}

typedef struct {
    double A, B, E;
} Sums;

typedef struct {
    long ia;
    double A1, B1, E1;
} First;

/* the partial cell [a, s_ia+1] of every interval starting at a (facegrid.first_partial) */
static First first_partial(double a, double h0, const double *par, const Table *t)
{
    long nx = (long)par[NX];
    double ds = par[L0] / (nx - 1);
    First f;
    f.ia = face_cell_of(a, par);
    double s_first = (f.ia + 1) * ds;
    if (s_first > a) {
        Partial p = partial_cell(a, s_first, h0, par, t);
        f.A1 = p.d * (p.c + 0.5 * p.e * p.d) / p.G;
        f.B1 = p.d / p.G;
        f.E1 = p.e * p.d;
    } else {
        f.A1 = 0.0;
        f.B1 = 0.0;
        f.E1 = 0.0;
    }
    return f;
}

/* flux-form sums of [a, b] (facegrid.span_sums_from) */
static Sums span_sums(double a, double b, double h0, const First *f, const double *par, const Table *t,
                      const double *cum)
{
    long nx = (long)par[NX];
    double ds = par[L0] / (nx - 1);
    Sums r = {0.0, 0.0, 0.0};
    if (b <= a)
        return r;
    long ia = f->ia, ib = face_cell_of(b, par);
    if (ia == ib) {
        Partial p = partial_cell(a, b, h0, par, t);
        r.A = p.d * (p.c + 0.5 * p.e * p.d) / p.G;
        r.B = p.d / p.G;
        r.E = p.e * p.d;
        return r;
    }
    double s_last = ib * ds;
    double A = f->A1, B = f->B1, Ea = f->E1;
    long j0 = ia + 1, j1 = ib;
    A += CUM(C_A, j1) - CUM(C_A, j0) + (Ea - CUM(C_E, j0)) * (CUM(C_B, j1) - CUM(C_B, j0));
    B += CUM(C_B, j1) - CUM(C_B, j0);
    double E = Ea + CUM(C_E, j1) - CUM(C_E, j0);
    if (b > s_last) {
        Partial p = partial_cell(s_last, b, h0, par, t);
        A += p.d * (p.c + E + 0.5 * p.e * p.d) / p.G;
        B += p.d / p.G;
        E += p.e * p.d;
    }
    r.A = A;
    r.B = B;
    r.E = E;
    return r;
}

/* ---- cavitation (ringpack.cavitation) */
static double rupture_pressure(const double *par)
{
    if ((int)par[BC] == OPEN_END)
        return par[P_SAT];
    return fmin_py(par[P_CAV], par[P_LEAD]);
}

static double dry_trailing_pressure(const double *par)
{
    return (int)par[BC] == OPEN_END ? par[P_SAT] : par[P_CAV];
}

static double inlet_flux(double a, double b, double p_b, double h0, const First *f, const double *par,
                         const Table *t, const double *cum, double *E)
{
    Sums s = span_sums(a, b, h0, f, par, t, cum);
    *E = s.E;
    return (par[P_LEAD] - p_b + s.A) / s.B;
}

static double rupture_residual(double b, double a, double h0, const First *f, const double *par,
                               const Table *t, const double *cum)
{
    double E;
    double q_a = inlet_flux(a, b, rupture_pressure(par), h0, f, par, t, cum, &E);
    return couette_flux(h0 + film_shape(b, par, t), par) - (q_a - E);
}

static void full_film_scan(double a, double q_a, double p_r, const double *par, const double *cum,
                           Sums first, double *s_peak_out, double *p_peak_out, double *p_dip)
{
    long nx = (long)par[NX];
    double ds = par[L0] / (nx - 1);
    long ia = face_cell_of(a, par), j0 = ia + 1;
    double A1 = first.A, B1 = first.B, E1 = first.E;
    double p_a = par[P_LEAD];
    double tol = 1e-9 * (fabs(par[P_LEAD]) + fabs(par[P_TRAIL]) + 1.0);
    double p_peak = p_a, s_peak = a;
    int seen_above = p_a >= p_r - tol;
    for (long j = j0; j < nx - 1; j++) {
        double A = A1 + CUM(C_A, j) - CUM(C_A, j0) + (E1 - CUM(C_E, j0)) * (CUM(C_B, j) - CUM(C_B, j0));
        double B = B1 + CUM(C_B, j) - CUM(C_B, j0);
        double p = p_a + A - q_a * B;
        if (p > p_peak + tol) {
            p_peak = p;
            s_peak = j * ds;
        }
        if (p >= p_r - tol)
            seen_above = 1;
        else if (seen_above) {
            *s_peak_out = s_peak;
            *p_peak_out = p_peak;
            *p_dip = p;
            return;
        }
    }
    *s_peak_out = s_peak;
    *p_peak_out = p_peak;
    *p_dip = 1e300;
}

static void rupture_cell(double lo, double a, double p_r, Sums first, const double *par, const double *face,
                         const double *cum, double *lo_out, double *hi_out)
{
    long nx = (long)par[NX], ncell = nx - 1;
    double l0 = par[L0];
    double ds = l0 / (nx - 1);
    long ia = face_cell_of(a, par), j0 = ia + 1;
    double A1 = first.A, B1 = first.B, E1 = first.E;
    double p_a = par[P_LEAD];
    long j_start = (long)(lo / ds) + 1;
    if (j0 > j_start)
        j_start = j0;
    double prev = lo;
    for (long j = j_start; j < nx; j++) {
        double A = A1 + CUM(C_A, j) - CUM(C_A, j0) + (E1 - CUM(C_E, j0)) * (CUM(C_B, j) - CUM(C_B, j0));
        double B = B1 + CUM(C_B, j) - CUM(C_B, j0);
        double E = E1 + CUM(C_E, j) - CUM(C_E, j0);
        double q_a = (p_a - p_r + A) / B;
        double c = j == nx - 1 ? FACE(F_C, nx - 2) : 0.5 * (FACE(F_C, j - 1) + FACE(F_C, j));
        if (c - (q_a - E) > 0.0) {
            *lo_out = prev;
            *hi_out = fmin_py(j * ds, l0);
            return;
        }
        prev = j * ds;
    }
    *lo_out = lo;
    *hi_out = l0;
}

static double illinois_point(double lo, double hi, double f_lo, double f_hi)
{
    double x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
    if (!(lo < x && x < hi))
        x = 0.5 * (lo + hi);
    return x;
}

static void illinois_update(double x, double f, double *lo, double *hi, double *f_lo, double *f_hi, int *side)
{
    if ((f > 0.0) == (*f_lo > 0.0)) {
        *lo = x;
        *f_lo = f;
        if (*side == -1)
            *f_hi *= 0.5;
        *side = -1;
    } else {
        *hi = x;
        *f_hi = f;
        if (*side == 1)
            *f_lo *= 0.5;
        *side = 1;
    }
}

static double illinois_b(double lo, double hi, double g_lo, double g_hi, double a, double h0, const First *f,
                         const double *par, const Table *t, const double *cum)
{
    if (hi <= lo)
        return hi;
    double tol = 1e-13 * par[L0];
    int side = 0;
    double b = hi;
    for (int it = 0; it < MAX_BISECT; it++) {
        if (hi - lo <= tol)
            break;
        b = illinois_point(lo, hi, g_lo, g_hi);
        double g = rupture_residual(b, a, h0, f, par, t, cum);
        if (g == 0.0)
            return b;
        illinois_update(b, g, &lo, &hi, &g_lo, &g_hi, &side);
    }
    return b;
}

static void solve_span(double h0, double a, const double *par, const Table *t, const double *face,
                       const double *cum, double *b_out, double *q_out, int *regime)
{
    double l0 = par[L0];
    if (a >= l0) {
        *b_out = l0;
        *q_out = 0.0;
        *regime = REGIME_EMPTY;
        return;
    }
    First f = first_partial(a, h0, par, t);
    double E_full;
    double q_full = inlet_flux(a, l0, par[P_TRAIL], h0, &f, par, t, cum, &E_full);
    int bc = (int)par[BC];
    if (bc == HALF_SOMMERFELD) {
        *b_out = l0;
        *q_out = q_full;
        *regime = REGIME_FULL;
        return;
    }
    double p_r = rupture_pressure(par);
    long nx = (long)par[NX];
    double ds = l0 / (nx - 1);
    long ia = face_cell_of(a, par);
    double s_first = (ia + 1) * ds;
    Sums first = span_sums(a, s_first, h0, &f, par, t, cum);
    double s_peak, p_peak, p_dip;
    full_film_scan(a, q_full, p_r, par, cum, first, &s_peak, &p_peak, &p_dip);
    if (p_dip >= p_r) {
        *b_out = l0;
        *q_out = q_full;
        *regime = REGIME_FULL;
        return;
    }
    double lo = fmax_py(s_peak - ds, a + 1e-9 * l0);
    double hi = l0;
    rupture_cell(lo, a, p_r, first, par, face, cum, &lo, &hi);
    double g_lo = rupture_residual(lo, a, h0, &f, par, t, cum);
    double g_hi = rupture_residual(hi, a, h0, &f, par, t, cum);
    for (int k = 0; k < 4; k++) {
        if (g_lo > 0.0 && lo > a + 1e-9 * l0) {
            hi = lo;
            g_hi = g_lo;
            lo = fmax_py(lo - ds, a + 1e-9 * l0);
            g_lo = rupture_residual(lo, a, h0, &f, par, t, cum);
        } else if (g_hi < 0.0 && hi < l0) {
            lo = hi;
            g_lo = g_hi;
            hi = fmin_py(hi + ds, l0);
            g_hi = rupture_residual(hi, a, h0, &f, par, t, cum);
        } else
            break;
    }
    if (g_lo > 0.0 || g_hi < 0.0) {
        lo = fmax_py(s_peak - ds, a + 1e-9 * l0);
        hi = l0;
        g_lo = rupture_residual(lo, a, h0, &f, par, t, cum);
        g_hi = rupture_residual(hi, a, h0, &f, par, t, cum);
    }
    if (g_lo > 0.0) {
        g_hi = g_lo;
        hi = lo;
    }
    double E;
    if (g_hi < 0.0) {
        *q_out = inlet_flux(a, l0, p_r, h0, &f, par, t, cum, &E);
        *b_out = l0;
        *regime = REGIME_RUPTURE;
        return;
    }
    double b = illinois_b(lo, hi, g_lo, g_hi, a, h0, &f, par, t, cum);
    *q_out = inlet_flux(a, b, p_r, h0, &f, par, t, cum, &E);
    *b_out = b;
    *regime = REGIME_RUPTURE;
}

/* ---- the load pass over the wetted cells, read from the face grid (ringpack.film.load_pass_face) */
typedef struct {
    double d, h, G, c, e, dG, dc, de;
} Full;

static Full cell_between(double s0, double s1, double h0, double hdot, const double *par, const Table *t)
{
    Full r;
    r.h = h0 + film_shape(0.5 * (s0 + s1), par, t);
    Cell k = cell_coefficients(r.h, hdot, par);
    r.d = s1 - s0;
    r.G = k.G;
    r.c = k.c;
    r.e = k.e;
    r.dG = k.dG;
    r.dc = k.dc;
    r.de = k.de;
    return r;
}

typedef struct {
    double E, dE, D, Bs;
} Acc1;

static inline void pass1_cell(double d, double G, double c, double e, double dG, double dc, double de, double q_a,
                              Acc1 *a)
{
    double Em = a->E + 0.5 * e * d;
    double dEm = a->dE + 0.5 * de * d;
    a->D += d * ((dc + dEm) / G - (c + Em - q_a) * dG / (G * G));
    a->Bs += d / G;
    a->E += e * d;
    a->dE += de * d;
}

typedef struct {
    double E, dE, pd, p, W, dW, bcum, ib, p_max;
} Acc2;

static inline void pass2_cell(double d, double G, double c, double e, double dG, double dc, double de, double q_a,
                              double dq, double p_clip, int clip, Acc2 *a)
{
    double p0 = a->p;
    double p1 = p0 + d * (c + a->E + 0.5 * e * d - q_a) / G;
    double Em = a->E + 0.5 * e * d;
    double dEm = a->dE + 0.5 * de * d;
    double pd_next = a->pd + d * ((dc + dEm - dq) / G - (c + Em - q_a) * dG / (G * G));
    if (clip) {
        double w0 = p0 > p_clip ? 1.0 : 0.0;
        double w1 = p1 > p_clip ? 1.0 : 0.0;
        a->dW += 0.5 * d * (w0 * a->pd + w1 * pd_next);
        a->W += 0.5 * d * (fmax_py(p0, p_clip) + fmax_py(p1, p_clip));
    } else {
        a->dW += 0.5 * d * (a->pd + pd_next);
        a->W += 0.5 * d * (p0 + p1);
    }
    a->E += e * d;
    a->dE += de * d;
    double b_next = a->bcum + d / G;
    a->ib += 0.5 * d * (a->bcum + b_next);
    a->bcum = b_next;
    a->pd = pd_next;
    a->p = p1;
    if (p1 > a->p_max)
        a->p_max = p1;
}

typedef struct {
    double W, dW, q_b, dq, Bs, ib, dE, p_max;
} Load;

static Load load_pass_face(double a, double b, double h0, double p_lead, double q_a, double p_clip, int clip,
                           const double *par, const Table *t, const double *face)
{
    long nx = (long)par[NX], ncell = nx - 1;
    double ds = par[L0] / (nx - 1);
    double hdot = par[SV0] + par[SV1] * h0;
    long ia = face_cell_of(a, par), ib = face_cell_of(b, par);
    Full first, last;
    long j_end;
    int has_last;
    if (ia == ib) {
        first = cell_between(a, b, h0, hdot, par, t);
        j_end = ia + 1;
        has_last = 0;
    } else {
        first = cell_between(a, (ia + 1) * ds, h0, hdot, par, t);
        j_end = ib;
        has_last = b > ib * ds;
    }
    if (has_last)
        last = cell_between(ib * ds, b, h0, hdot, par, t);
    Acc1 a1 = {0.0, 0.0, 0.0, 0.0};
    pass1_cell(first.d, first.G, first.c, first.e, first.dG, first.dc, first.de, q_a, &a1);
    for (long j = ia + 1; j < j_end; j++)
        pass1_cell(ds, FACE(F_G, j), FACE(F_C, j), FACE(F_E, j), FACE(F_DG, j), FACE(F_DC, j), FACE(F_DE, j), q_a,
                   &a1);
    if (has_last)
        pass1_cell(last.d, last.G, last.c, last.e, last.dG, last.dc, last.de, q_a, &a1);
    double dq = a1.Bs > 0.0 ? a1.D / a1.Bs : 0.0;
    Acc2 a2 = {0.0, 0.0, 0.0, p_lead, 0.0, 0.0, 0.0, 0.0, p_lead};
    pass2_cell(first.d, first.G, first.c, first.e, first.dG, first.dc, first.de, q_a, dq, p_clip, clip, &a2);
    for (long j = ia + 1; j < j_end; j++)
        pass2_cell(ds, FACE(F_G, j), FACE(F_C, j), FACE(F_E, j), FACE(F_DG, j), FACE(F_DC, j), FACE(F_DE, j), q_a,
                   dq, p_clip, clip, &a2);
    if (has_last)
        pass2_cell(last.d, last.G, last.c, last.e, last.dG, last.dc, last.de, q_a, dq, p_clip, clip, &a2);
    Load r = {a2.W, a2.dW, q_a - a2.E, dq, a1.Bs, a2.ib, a2.dE, a2.p_max};
    return r;
}

/* db/dh0 of the rupture point, as ringpack.film.rupture_shift. */
static double rupture_shift(double h0, double b, double dq, double de_span, const double *par, const Table *t)
{
    double l0 = par[L0];
    double ds = 1e-4 * l0;
    double hb = h0 + film_shape(b, par, t);
    Cell k = cell_coefficients(hb, par[SV0] + par[SV1] * h0, par);
    double slope = (film_shape(fmin_py(b + ds, l0), par, t) - film_shape(fmax_py(b - ds, 0.0), par, t))
                   / (fmin_py(b + ds, l0) - fmax_py(b - ds, 0.0));
    double denom = k.dc * slope + k.e;
    if (denom == 0.0)
        return 0.0;
    return -(k.dc + de_span - dq) / denom;
}

/* Gas on the unwetted face [b, l0], as ringpack.gasface.leak_face_load: (W, dW/dh0, dW/db). */
typedef struct { double w, dw, dwb; } Gas;

static Gas leak_face_load(double b, double p_r, double p_dry, const double *par, const double *face,
                          const double *cum)
{
    double l0 = par[L0];
    Gas g = {0.0, 0.0, 0.0};
    if (b >= l0)
        return g;
    if (p_r == p_dry || p_r <= 0.0 || p_dry <= 0.0) {
        g.w = p_dry * (l0 - b);
        g.dwb = -p_dry;
        return g;
    }
    long nx = (long)par[NX], ncell = nx - 1;
    double ds = l0 / (nx - 1);
    long ib = face_cell_of(b, par);
    double g_b = FACE(F_G, ib);
    double d1 = (ib + 1) * ds - b;
    double r1 = d1 / g_b;
    double c1 = CUM(C_B, ib + 1);
    double r_tot = r1 + (CUM(C_B, nx - 1) - c1);
    double inv_r = 1.0 / r_tot;
    double p_r2 = p_r * p_r;
    double span2 = p_dry * p_dry - p_r2;
    double p_prev = p_r, kdr_prev = 0.0, kphi_prev = 0.0, kb_prev = 0.0;
    double dr = -d1 * FACE(F_DG, ib) / (g_b * g_b);
    double w = 0.0, i_kdr = 0.0, i_kphi = 0.0, i_kb = 0.0, width = d1, end = 0.0;
    for (long j = ib + 1; j < nx; j++) {
        double phi = (r1 + (CUM(C_B, j) - c1)) * inv_r;
        double p = sqrt(p_r2 + span2 * phi);
        double k = 0.5 * span2 / p;
        double kdr = k * dr, kphi = k * phi, kb = k * (phi - 1.0);
        if (j == ib + 1)
            end = -0.5 * (p_prev + p);
        w += 0.5 * width * (p_prev + p);
        i_kdr += 0.5 * width * (kdr_prev + kdr);
        i_kphi += 0.5 * width * (kphi_prev + kphi);
        i_kb += 0.5 * width * (kb_prev + kb);
        p_prev = p;
        kdr_prev = kdr;
        kphi_prev = kphi;
        kb_prev = kb;
        if (j < nx - 1) {
            double gj = FACE(F_G, j);
            dr -= ds * FACE(F_DG, j) / (gj * gj);
        }
        width = ds;
    }
    g.w = w;
    g.dw = (i_kdr - dr * i_kphi) * inv_r;
    g.dwb = end + i_kb * inv_r / g_b;
    return g;
}

/* One evaluation, as ringpack.film.evaluate: face (NFACE x (nx-1), profile rows filled), cum (3 x nx),
 * res (NRES). */
void film_evaluate(double h0, int mode, double q_target, double a_max, const double *par, const double *tx,
                   const double *tf, long ntab, double *face, double *cum, double *res)
{
    Table t = {tx, tf, ntab};
    long nx = (long)par[NX], ncell = nx - 1;
    face_precompute(h0, par, face, cum);
    double l0 = par[L0];
    double a, b, q_a;
    int regime;
    if (mode == MODE_INLET) {
        a = a_max;
        solve_span(h0, a, par, &t, face, cum, &b, &q_a, &regime);
    } else if (mode == MODE_EMPTY) {
        a = a_max;
        b = a_max;
        q_a = q_target;
        regime = REGIME_EMPTY;
    } else {
        a = 0.0;
        solve_span(h0, a, par, &t, face, cum, &b, &q_a, &regime);
    }
    int clip = (int)par[BC] == HALF_SOMMERFELD;
    Gas gas;
    if (regime == REGIME_RUPTURE || regime == REGIME_EMPTY) {
        gas = leak_face_load(b, rupture_pressure(par), dry_trailing_pressure(par), par, face, cum);
    } else {
        gas.w = par[P_TRAIL] * (l0 - b);
        gas.dw = 0.0;
        gas.dwb = 0.0;
    }
    double w_oil, dw_oil, q_b, p_max, dq, dqa, dwa;
    if (regime == REGIME_EMPTY || b <= a) {
        w_oil = 0.0;
        dw_oil = 0.0;
        q_b = q_a;
        p_max = par[P_LEAD];
        dq = 0.0;
        dqa = 0.0;
        dwa = 0.0;
    } else {
        Load L = load_pass_face(a, b, h0, par[P_LEAD], q_a, par[P_CAV], clip, par, &t, face);
        w_oil = L.W;
        dw_oil = L.dW;
        q_b = L.q_b;
        dq = L.dq;
        p_max = L.p_max;
        double jump = rupture_pressure(par) + gas.dwb;
        if (regime == REGIME_RUPTURE && jump != 0.0)
            dw_oil += jump * rupture_shift(h0, b, dq, L.dE, par, &t);
        Cell k = cell_coefficients(h0 + film_shape(a, par, &t), par[SV0] + par[SV1] * h0, par);
        dqa = (q_a - k.c) / (k.G * L.Bs) - k.e;
        dwa = (q_a - k.c) / k.G * (b - a) - (k.e + dqa) * L.ib;
        if (clip && p_max < par[P_CAV])
            p_max = par[P_CAV];
    }
    double ds = l0 / (nx - 1);
    double w_asp = 0.0, dw_asp = 0.0;
    for (long m = 0; m < ncell; m++) {
        w_asp += FACE(F_PASP, m) * ds;
        dw_asp += FACE(F_DPASP, m) * ds;
    }
    res[R_W] = w_oil + par[P_LEAD] * a + gas.w + w_asp;
    res[R_DW] = dw_oil + gas.dw + dw_asp;
    res[R_A] = a;
    res[R_B] = b;
    res[R_QA] = q_a;
    res[R_QB] = q_b;
    res[R_PMAX] = p_max;
    res[R_REGIME] = regime;
    res[R_WOIL] = w_oil;
    res[R_WASP] = w_asp;
    res[R_DWASP] = dw_asp;
    res[R_DQ] = dq;
    res[R_DQA] = dqa;
    res[R_DWA] = dwa;
}

/* Evaluate n sampled states (par rows of NPAR, one face array per sample's ring) and keep the results:
 * the benchmark's loop, with nothing but the evaluations inside. */
void film_evaluate_many(long n, const double *pars, const long *ring, const double *h0, const long *mode,
                        const double *a_max, const double *tx, const double *tf, long ntab, double *faces,
                        long face_size, double *cum, double *res_out)
{
    for (long i = 0; i < n; i++)
        film_evaluate(h0[i], (int)mode[i], 0.0, a_max[i], pars + i * NPAR, tx, tf, ntab,
                      faces + ring[i] * face_size, cum, res_out + i * NRES);
}
