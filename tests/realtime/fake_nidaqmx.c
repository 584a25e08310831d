/* A fake NI-DAQmx C library for the compiled cycle's tests: the per-cycle calls only.
 *
 * It exports the driver functions the compiled cycle calls (same names and signatures as
 * NIDAQmx.h) plus a small scripting API (fake_*) the tests call through ctypes. Tasks are
 * the handles the fake nidaqmx package (_fake_nidaqmx.py) gives its Task objects; it
 * registers them here when they start. Every call is recorded (function, task, value,
 * time); a script can make one call refuse (return an error code, with a message for
 * DAQmxGetExtendedErrorInfo) and a range of calls take a given time (a bus round trip).
 *
 * Hardware-timed single point: a task registered with a period has a sample clock that
 * ticks every period from its start. DAQmxWaitForNextSampleClock returns at the next tick
 * after the last one waited for, or at once with isLate set if more than one tick passed;
 * a read after a wait returns the sample of that tick, a read without one waits for the
 * next. A sample is volts + per_tick * tick (hardware-timed) or volts + per_read * reads.
 * A watchdog task expires `timeout` seconds after its last reset; a write after expiry
 * fails as the real driver's does.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

typedef void *TaskHandle;
typedef int32_t int32;
typedef uint32_t bool32;
typedef double float64;

enum { READ = 0, WRITE = 1, WAIT = 2, WATCHDOG = 3, FUNCTIONS = 4 };

typedef struct {
    int32 function;
    int32 code;
    int64_t task;
    double value;
    double time;
} Call;

typedef struct {
    int64_t handle;
    double period, start, volts, per_tick, per_read, timeout, last_reset;
    long last_tick, reads;
    int waited, watchdog;
} Task;

#define MAX_CALLS 2000000
#define MAX_TASKS 16
#define WRITE_AFTER_EXPIRY (-200678)

static Call calls[MAX_CALLS];
static long n_calls;
static Task tasks[MAX_TASKS];
static int n_tasks;
static long counts[FUNCTIONS];
static int refuse_function = -1;
static long refuse_at = -1;
static int32 refuse_code;
static int slow_function = -1;
static long slow_from, slow_to;
static double slow_seconds;
static char last_error[512];

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void spin_until(double t) {
    while (now() < t) {
    }
}

static Task *find(TaskHandle handle) {
    for (int i = 0; i < n_tasks; i++)
        if (tasks[i].handle == (int64_t)handle) return &tasks[i];
    return NULL;
}

static int32 record(int function, TaskHandle task, double value, int32 code) {
    if (n_calls < MAX_CALLS) {
        Call *call = &calls[n_calls++];
        call->function = function;
        call->code = code;
        call->task = (int64_t)task;
        call->value = value;
        call->time = now();
    }
    return code;
}

/* The script of this call: its latency, and its refusal (0 if none). */
static int32 scripted(int function) {
    long i = counts[function]++;
    if (function == slow_function && i >= slow_from && i < slow_to) spin_until(now() + slow_seconds);
    if (function == refuse_function && i == refuse_at) {
        snprintf(last_error, sizeof last_error, "fake refusal of call %ld (code %d)", i,
                 refuse_code);
        return refuse_code;
    }
    return 0;
}

static void tick_wait(Task *task, bool32 *is_late) {
    long tick = (long)((now() - task->start) / task->period);
    int late = tick > task->last_tick + 1;
    if (tick <= task->last_tick) {
        tick = task->last_tick + 1;
        spin_until(task->start + tick * task->period);
    }
    task->last_tick = tick;
    task->waited = 1;
    if (is_late) *is_late = late;
}

static int expired(void) {
    for (int i = 0; i < n_tasks; i++)
        if (tasks[i].watchdog && now() - tasks[i].last_reset > tasks[i].timeout) return 1;
    return 0;
}

/* ---- the scripting API ---- */

void fake_reset(void) {
    n_calls = n_tasks = 0;
    memset(counts, 0, sizeof counts);
    refuse_function = slow_function = -1;
    last_error[0] = 0;
}

void fake_task(int64_t handle, double period, double volts, double per_tick, double per_read) {
    Task *task = find((TaskHandle)handle);
    if (!task && n_tasks < MAX_TASKS) task = &tasks[n_tasks++];
    if (!task) return;
    memset(task, 0, sizeof *task);
    task->handle = handle;
    task->period = period;
    task->start = now();
    task->volts = volts;
    task->per_tick = per_tick;
    task->per_read = per_read;
    task->last_tick = -1;
}

void fake_watchdog(int64_t handle, double timeout) {
    fake_task(handle, 0.0, 0.0, 0.0, 0.0);
    Task *task = find((TaskHandle)handle);
    task->watchdog = 1;
    task->timeout = timeout;
    task->last_reset = now();
}

void fake_watchdog_reset(int64_t handle) { find((TaskHandle)handle)->last_reset = now(); }

int fake_watchdog_expired(int64_t handle) {
    Task *task = find((TaskHandle)handle);
    return task && task->watchdog && now() - task->last_reset > task->timeout;
}

void fake_refuse(int function, long at, int32 code) {
    refuse_function = function;
    refuse_at = at;
    refuse_code = code;
}

void fake_slow(int function, long from, long to, double seconds) {
    slow_function = function;
    slow_from = from;
    slow_to = to;
    slow_seconds = seconds;
}

/* The next on-demand reading of a task as the nidaqmx package's read gets it: one of the
 * task's reads (one device, one count), but not a call of the cycle, so not recorded. */
double fake_package_read(int64_t handle) {
    Task *task = find((TaskHandle)handle);
    if (!task) return NAN; /* not registered: the run stops on a bad measurement */
    double value = task->volts + task->per_read * task->reads;
    task->reads++;
    return value;
}

long fake_calls(Call *out, long most) {
    long n = n_calls < most ? n_calls : most;
    memcpy(out, calls, n * sizeof(Call));
    return n;
}

/* ---- the driver functions ---- */

int32 DAQmxReadAnalogScalarF64(TaskHandle handle, float64 timeout, float64 *value,
                               bool32 *reserved) {
    int32 code = scripted(READ);
    Task *task = find(handle);
    if (code == 0) {
        if (task->period > 0.0) {
            if (!task->waited) tick_wait(task, NULL);
            task->waited = 0;
            *value = task->volts + task->per_tick * task->last_tick;
        } else {
            *value = task->volts + task->per_read * task->reads;
        }
        task->reads++;
    }
    return record(READ, handle, code == 0 ? *value : 0.0, code);
}

int32 DAQmxWriteAnalogScalarF64(TaskHandle handle, bool32 auto_start, float64 timeout,
                                float64 value, bool32 *reserved) {
    int32 code = scripted(WRITE);
    if (code == 0 && expired()) {
        snprintf(last_error, sizeof last_error, "Write failed, because the watchdog timer expired.");
        code = WRITE_AFTER_EXPIRY;
    }
    return record(WRITE, handle, value, code);
}

int32 DAQmxWaitForNextSampleClock(TaskHandle handle, float64 timeout, bool32 *is_late) {
    int32 code = scripted(WAIT);
    if (code == 0) tick_wait(find(handle), is_late);
    return record(WAIT, handle, code == 0 ? (double)*is_late : 0.0, code);
}

int32 DAQmxControlWatchdogTask(TaskHandle handle, int32 action) {
    int32 code = scripted(WATCHDOG);
    if (code == 0) fake_watchdog_reset((int64_t)handle);
    return record(WATCHDOG, handle, (double)action, code);
}

int32 DAQmxGetExtendedErrorInfo(char *buffer, uint32_t size) {
    snprintf(buffer, size, "%s", last_error);
    return 0;
}
