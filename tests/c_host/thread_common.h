/*
 * What the threaded C hosts share (thread_host.c for FMI 2.0, fmi3_thread_host.c for
 * FMI 3.0): the config file, the jobs, the inputs and the hash of the outputs, and the
 * main program that runs one thread per job, all at once behind a barrier (parallel) or
 * one after another (serial). Each host defines its run(), which calls the FMI API of its
 * version, and calls host_main(). The config format and the output are documented in
 * thread_host.c.
 */
#ifndef THREAD_COMMON_H
#define THREAD_COMMON_H

#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_THREADS 64
#define MAX_VARS 256

typedef struct {
    char lib[4096], guid[128], uri[4096];
    int steps, n_in, n_out, n_int, unload;
    unsigned int in_vr[MAX_VARS], out_vr[MAX_VARS], int_vr[MAX_VARS];
    double in_start[MAX_VARS];
    int32_t int_val[MAX_VARS];
    /* results */
    uint64_t hash;
    double last;
} Job;

static Job jobs[MAX_THREADS];
static int n_jobs = 0;
static pthread_barrier_t barrier;
static int parallel = 0;

static void die(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(code);
}

static void *sym(void *h, const char *name)
{
    void *f = dlsym(h, name);
    if (!f) die(3, "dlsym %s: %s", name, dlerror());
    return f;
}

/* the inputs before step k: start_m + a_m sin(0.37 (k + 1) (m + 1)), a_m = 0.01 max(1, |start_m|) */
static void inputs_at(const Job *j, int k, double *u)
{
    for (int m = 0; m < j->n_in; m++) {
        double a = 0.01 * fmax(1.0, fabs(j->in_start[m]));
        u[m] = j->in_start[m] + a * sin(0.37 * (k + 1) * (m + 1));
    }
}

/* 64-bit FNV-1a of the n doubles y, continued from hash */
static uint64_t hash_outputs(uint64_t hash, const double *y, int n)
{
    const unsigned char *b = (const unsigned char *)y;
    for (size_t q = 0; q < (size_t)n * sizeof(double); q++) {
        hash ^= b[q];
        hash *= 1099511628211ull;
    }
    return hash;
}

#define HASH_START 1469598103934665603ull

static void read_config(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) die(2, "cannot open %s", path);
    char key[32];
    Job *j = NULL;
    while (fscanf(f, "%31s", key) == 1) {
        if (strcmp(key, "fmu") == 0) {
            if (n_jobs == MAX_THREADS) die(2, "too many threads");
            j = &jobs[n_jobs++];
            memset(j, 0, sizeof *j);
            j->steps = 1000;
            if (fscanf(f, "%4095s %127s %4095s", j->lib, j->guid, j->uri) != 3) die(2, "bad fmu");
        } else if (!j) {
            die(2, "%s before fmu", key);
        } else if (strcmp(key, "steps") == 0) {
            if (fscanf(f, "%d", &j->steps) != 1) die(2, "bad steps");
        } else if (strcmp(key, "unload") == 0) {
            if (fscanf(f, "%d", &j->unload) != 1) die(2, "bad unload");
        } else if (strcmp(key, "inputs") == 0) {
            if (fscanf(f, "%d", &j->n_in) != 1 || j->n_in < 0 || j->n_in > MAX_VARS) die(2, "bad inputs");
            for (int m = 0; m < j->n_in; m++)
                if (fscanf(f, "%u %lf", &j->in_vr[m], &j->in_start[m]) != 2) die(2, "bad input");
        } else if (strcmp(key, "outputs") == 0) {
            if (fscanf(f, "%d", &j->n_out) != 1 || j->n_out < 1 || j->n_out > MAX_VARS) die(2, "bad outputs");
            for (int m = 0; m < j->n_out; m++)
                if (fscanf(f, "%u", &j->out_vr[m]) != 1) die(2, "bad output");
        } else if (strcmp(key, "integer") == 0) {
            if (j->n_int == MAX_VARS || fscanf(f, "%u %d", &j->int_vr[j->n_int], &j->int_val[j->n_int]) != 2)
                die(2, "bad integer");
            j->n_int++;
        } else if (strcmp(key, "end") == 0) {
            j = NULL;
        } else {
            die(2, "unknown keyword %s", key);
        }
    }
    fclose(f);
    if (n_jobs == 0) die(2, "no fmu in %s", path);
}

static int host_main(int argc, char **argv, const char *prog, void *(*run)(void *))
{
    if (argc != 3 || (strcmp(argv[2], "parallel") && strcmp(argv[2], "serial")))
        die(2, "usage: %s <config-file> parallel|serial", prog);
    read_config(argv[1]);
    parallel = strcmp(argv[2], "parallel") == 0;
    pthread_t t[MAX_THREADS];
    if (parallel) {
        pthread_barrier_init(&barrier, NULL, (unsigned)n_jobs);
        for (int i = 0; i < n_jobs; i++)
            if (pthread_create(&t[i], NULL, run, (void *)(intptr_t)i) != 0) die(2, "pthread_create");
        for (int i = 0; i < n_jobs; i++) pthread_join(t[i], NULL);
        pthread_barrier_destroy(&barrier);
    } else {
        for (int i = 0; i < n_jobs; i++) {
            if (pthread_create(&t[i], NULL, run, (void *)(intptr_t)i) != 0) die(2, "pthread_create");
            pthread_join(t[i], NULL);
        }
    }
    for (int i = 0; i < n_jobs; i++)
        printf("thread %d steps %d hash %016llx last %.17g\n", i, jobs[i].steps,
               (unsigned long long)jobs[i].hash, jobs[i].last);
    return 0;
}

#endif
