/* STREAM-style triad a[i] = b[i] + s * c[i] with OpenMP, for the report's memory roofline.
 *
 *     gcc -O3 -fopenmp validation/stream_triad.c -o stream_triad && OMP_NUM_THREADS=2 ./stream_triad
 *
 * Prints the best of 10 repetitions as JSON: bytes moved per triad = 3 arrays x 8 bytes x n
 * (what STREAM counts; the write-allocate read of `a` comes on top on most machines, so this is
 * the traffic a kernel sees). Arrays of 2^25 doubles (256 MiB each) defeat every cache. */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>

int main(void) {
    const long n = 1L << 25;
    double *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b), *c = malloc(n * sizeof *c);
    if (!a || !b || !c) return 1;
#pragma omp parallel for
    for (long i = 0; i < n; i++) { a[i] = 0.0; b[i] = 1.0; c[i] = 2.0; }
    double best = 1e30;
    for (int r = 0; r < 10; r++) {
        double t0 = omp_get_wtime();
#pragma omp parallel for
        for (long i = 0; i < n; i++) a[i] = b[i] + 3.0 * c[i];
        double t = omp_get_wtime() - t0;
        if (t < best) best = t;
    }
    double check = 0.0;
    for (long i = 0; i < n; i += 4096) check += a[i];
    printf("{\"threads\": %d, \"triad_gb_s\": %.2f, \"check\": %.1f}\n", omp_get_max_threads(),
           3.0 * 8.0 * n / best / 1e9, check);
    return 0;
}
