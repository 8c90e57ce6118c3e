// The PPE's initial guess extrapolated from the last solutions, in place (src/parallel/
// guess.rs, whose host loop is the same formula): p holds the last solution pⁿ and gets
// the guess; h1, h2 hold pⁿ⁻¹, pⁿ⁻² and are shifted. order 0 records the history only
// (the first steps), 1 is 2pⁿ − pⁿ⁻¹, 2 is 3pⁿ − 3pⁿ⁻¹ + pⁿ⁻².
extern "C" __global__ void extrapolate_guess(double* p, double* h1, double* h2, int order,
                                             long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    double t = p[i];
    if (order == 1) {
        p[i] = 2.0 * t - h1[i];
    } else if (order == 2) {
        p[i] = 3.0 * t - 3.0 * h1[i] + h2[i];
    }
    h2[i] = h1[i];
    h1[i] = t;
}
