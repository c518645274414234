/* The A1 bus hot path in C: write / poll / read / check for a bus's motors, without the GIL.
 *
 * Why C: in Python each of the three syscalls of an exchange drops and retakes the GIL, and
 * with one thread per bus those hand-offs (and the cold caches after each blocked poll), not
 * the codec, set the driver's CPU per cycle. Here a bus thread takes the GIL once per cycle.
 *
 * exchange_buses(fds, packets, ids, replies, timeouts_ms) -> ((done, nread, errno), ...)
 *   per bus: packets, n commands of 34 bytes back to back (encoded, CRC included); ids, the
 *   n motor ids (bytes) the replies must carry; replies, a writable n * 78-byte buffer
 *   (reply k at k * 78). Per motor: one write, a poll, one read of at most 78 bytes (the
 *   steps of FdTransport.exchange_into). A reply of 78 bytes with header FE EE, the right id
 *   and a good STM32 CRC counts as done; anything else stops that bus and returns (k, nread)
 *   with the bytes read left in reply k for the Python general path (timeout: nread = 0).
 *   An OS error on motor k returns its errno (0 otherwise); end of file returns nread = -1.
 *   (n, 0, 0) when every motor of the bus answered. One bus is a batch of one.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <time.h>
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#define COMMAND_SIZE 34
#define FEEDBACK_SIZE 78
#define FEEDBACK_CRC_WORDS 18
#define FEEDBACK_CRC_AT 74

static uint32_t crc_table[256];

static void crc_init(void) {
    for (uint32_t i = 0; i < 256; i++) {
        uint32_t c = i << 24;
        for (int b = 0; b < 8; b++) c = (c & 0x80000000u) ? (c << 1) ^ 0x04C11DB7u : c << 1;
        crc_table[i] = c;
    }
}

/* STM32 hardware CRC: little-endian 32-bit words, each fed most significant byte first,
 * polynomial 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final xor (docs/a1_protocol.md#crc). */
static uint32_t crc32_core(const uint8_t *p, int words) {
    uint32_t crc = 0xFFFFFFFFu;
    for (int w = 0; w < words; w++, p += 4) {
        crc = (crc << 8) ^ crc_table[(crc >> 24) ^ p[3]];
        crc = (crc << 8) ^ crc_table[(crc >> 24) ^ p[2]];
        crc = (crc << 8) ^ crc_table[(crc >> 24) ^ p[1]];
        crc = (crc << 8) ^ crc_table[(crc >> 24) ^ p[0]];
    }
    return crc;
}

static int reply_ok(const uint8_t *r, uint8_t id) {
    if (r[0] != 0xFE || r[1] != 0xEE || r[2] != id) return 0;
    uint32_t stored = (uint32_t)r[FEEDBACK_CRC_AT] | ((uint32_t)r[FEEDBACK_CRC_AT + 1] << 8) |
                      ((uint32_t)r[FEEDBACK_CRC_AT + 2] << 16) | ((uint32_t)r[FEEDBACK_CRC_AT + 3] << 24);
    return crc32_core(r, FEEDBACK_CRC_WORDS) == stored;
}

/* 0 ok, -1 errno set. Writes the whole packet (a full output buffer waits for POLLOUT). */
static int write_all(int fd, const uint8_t *p, size_t n, int timeout_ms) {
    while (n) {
        ssize_t w = write(fd, p, n);
        if (w > 0) { p += w; n -= (size_t)w; continue; }
        if (w < 0 && errno == EINTR) continue;
        if (w < 0 && errno == EAGAIN) {
            struct pollfd pfd = {fd, POLLOUT, 0};
            int r = poll(&pfd, 1, timeout_ms);
            if (r < 0 && errno != EINTR) return -1;
            if (r == 0) { errno = ETIMEDOUT; return -1; }
            continue;
        }
        return -1;
    }
    return 0;
}

static long long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

#define MAX_BUSES 8

/* exchange_buses (contract at the top of the file): every bus's first command is written,
 * then one poll() over all waiting buses; each reply that arrives is read and checked and
 * that bus's next command written at once, so several buses run in parallel on the wire
 * from one thread with no hand-offs. A bus stops at its first bad reply; the others go on.
 * A bus thread (polling: threads) calls it with its own bus alone. */
static PyObject *exchange_buses(PyObject *self, PyObject *args) {
    PyObject *fds_o, *pk_o, *id_o, *rp_o, *tm_o;
    if (!PyArg_ParseTuple(args, "OOOOO", &fds_o, &pk_o, &id_o, &rp_o, &tm_o)) return NULL;
    Py_ssize_t nb = PySequence_Size(fds_o);
    if (nb < 0) return NULL;
    if (nb > MAX_BUSES || PySequence_Size(pk_o) != nb || PySequence_Size(id_o) != nb ||
        PySequence_Size(rp_o) != nb || PySequence_Size(tm_o) != nb) {
        PyErr_Format(PyExc_ValueError, "exchange_buses: 1..%d buses, one fd, packet row, id row, "
                     "reply buffer and timeout each", MAX_BUSES);
        return NULL;
    }
    int fd[MAX_BUSES], tmo_ms[MAX_BUSES];
    Py_buffer pk[MAX_BUSES], id[MAX_BUSES], rp[MAX_BUSES];
    Py_ssize_t n[MAX_BUSES], k[MAX_BUSES];
    ssize_t nread[MAX_BUSES];
    int err[MAX_BUSES], active[MAX_BUSES];
    long long deadline[MAX_BUSES];
    Py_ssize_t got = 0;
    PyObject *result = NULL;
    for (Py_ssize_t b = 0; b < nb; b++) {
        PyObject *f = PySequence_GetItem(fds_o, b), *p = PySequence_GetItem(pk_o, b),
                 *i = PySequence_GetItem(id_o, b), *r = PySequence_GetItem(rp_o, b);
        PyObject *tm = PySequence_GetItem(tm_o, b);
        int ok = f && p && i && r && tm;
        if (ok) fd[b] = (int)PyLong_AsLong(f);
        if (ok && fd[b] == -1 && PyErr_Occurred()) ok = 0;
        if (ok) tmo_ms[b] = (int)PyLong_AsLong(tm);
        if (ok && tmo_ms[b] == -1 && PyErr_Occurred()) ok = 0;
        Py_XDECREF(tm);
        if (ok && PyObject_GetBuffer(p, &pk[b], PyBUF_SIMPLE) < 0) ok = 0;
        if (ok && PyObject_GetBuffer(i, &id[b], PyBUF_SIMPLE) < 0) { PyBuffer_Release(&pk[b]); ok = 0; }
        if (ok && PyObject_GetBuffer(r, &rp[b], PyBUF_WRITABLE) < 0) {
            PyBuffer_Release(&pk[b]); PyBuffer_Release(&id[b]); ok = 0;
        }
        Py_XDECREF(f); Py_XDECREF(p); Py_XDECREF(i); Py_XDECREF(r);
        if (!ok) goto release;
        got = b + 1;
        n[b] = id[b].len;
        if (pk[b].len != n[b] * COMMAND_SIZE || rp[b].len < n[b] * FEEDBACK_SIZE) {
            PyErr_Format(PyExc_ValueError, "exchange_buses: bus %zd: %zd ids need %zd packet and %zd "
                         "reply bytes", b, n[b], n[b] * COMMAND_SIZE, n[b] * FEEDBACK_SIZE);
            goto release;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    int waiting = 0;
    for (Py_ssize_t b = 0; b < nb; b++) {
        k[b] = 0; nread[b] = 0; err[b] = 0; active[b] = 0;
        if (n[b] == 0) continue;
        if (write_all(fd[b], pk[b].buf, COMMAND_SIZE, tmo_ms[b]) < 0) { err[b] = errno; continue; }
        deadline[b] = now_ns() + tmo_ms[b] * 1000000LL;
        active[b] = 1; waiting++;
    }
    while (waiting) {
        struct pollfd pfd[MAX_BUSES];
        int map[MAX_BUSES], np = 0;
        long long t = now_ns(), first = 0;
        for (Py_ssize_t b = 0; b < nb; b++) {
            if (!active[b]) continue;
            if (!np || deadline[b] < first) first = deadline[b];
            pfd[np].fd = fd[b]; pfd[np].events = POLLIN; pfd[np].revents = 0; map[np++] = (int)b;
        }
        long long wait_ns = first - t;
        int wait_ms = wait_ns <= 0 ? 0 : (int)((wait_ns + 999999) / 1000000);
        int pr = poll(pfd, np, wait_ms);
        if (pr < 0) {
            if (errno == EINTR) continue;
            for (int q = 0; q < np; q++) { err[map[q]] = errno; active[map[q]] = 0; }
            break;
        }
        t = now_ns();
        for (int q = 0; q < np; q++) {
            int b = map[q];
            if (!(pfd[q].revents & (POLLIN | POLLERR | POLLHUP))) {
                if (t >= deadline[b]) { nread[b] = 0; active[b] = 0; waiting--; }  /* timeout */
                continue;
            }
            uint8_t *r = (uint8_t *)rp[b].buf + k[b] * FEEDBACK_SIZE;
            ssize_t m;
            do m = read(fd[b], r, FEEDBACK_SIZE); while (m < 0 && errno == EINTR);
            if (m < 0 && errno == EAGAIN) continue;  /* spurious: wait on */
            active[b] = 0; waiting--;
            if (m < 0) { err[b] = errno; continue; }
            if (m == 0) { nread[b] = -1; continue; }  /* end of file */
            if (m != FEEDBACK_SIZE || !reply_ok(r, ((uint8_t *)id[b].buf)[k[b]])) { nread[b] = m; continue; }
            nread[b] = 0;
            if (++k[b] == n[b]) continue;
            if (write_all(fd[b], (uint8_t *)pk[b].buf + k[b] * COMMAND_SIZE, COMMAND_SIZE, tmo_ms[b]) < 0) {
                err[b] = errno; continue;
            }
            deadline[b] = now_ns() + tmo_ms[b] * 1000000LL;
            active[b] = 1; waiting++;
        }
    }
    Py_END_ALLOW_THREADS
    result = PyTuple_New(nb);
    for (Py_ssize_t b = 0; result && b < nb; b++) {
        PyObject *t = Py_BuildValue("nni", k[b], (Py_ssize_t)(err[b] ? 0 : nread[b]), err[b]);
        if (!t) { Py_CLEAR(result); break; }
        PyTuple_SET_ITEM(result, b, t);
    }
release:
    for (Py_ssize_t b = 0; b < got; b++) {
        PyBuffer_Release(&pk[b]); PyBuffer_Release(&id[b]); PyBuffer_Release(&rp[b]);
    }
    return result;
}

static void put_u32(uint8_t *p, uint32_t v) { p[0] = v; p[1] = v >> 8; p[2] = v >> 16; p[3] = v >> 24; }
static void put_u16(uint8_t *p, uint16_t v) { p[0] = v; p[1] = v >> 8; }
static double clampd(double x, double lo, double hi) { return x < lo ? lo : x > hi ? hi : x; }

/* encode(motor_id, mode, tau, dq, q, kp, kd) -> 34 bytes, or None for a value that
 * CommandEncoder.encode rejects (an id or mode out of the protocol, a non-finite value):
 * the caller then encodes in Python, which raises the typed error. Same scaling, clamping
 * and truncation toward zero as a1_protocol (a test compares them byte for byte). */
static PyObject *encode(PyObject *self, PyObject *args) {
    int id, mode;
    double tau, dq, q, kp, kd;
    if (!PyArg_ParseTuple(args, "iiddddd", &id, &mode, &tau, &dq, &q, &kp, &kd)) return NULL;
    if (!(id == 0 || id == 1 || id == 2 || id == 0xBB) || !(mode == 0 || mode == 5 || mode == 10 || mode == 11))
        Py_RETURN_NONE;
    double t = tau * 256.0, w = dq * 128.0, p = q * (16384.0 / 6.2832), kpr = kp * 2048.0, kwr = kd * 1024.0;
    if (!isfinite(t) || !isfinite(w) || !isfinite(p) || !isfinite(kpr) || !isfinite(kwr)) Py_RETURN_NONE;
    uint8_t b[COMMAND_SIZE] = {0xFE, 0xEE, (uint8_t)id, 0, (uint8_t)mode, 0xFF};
    put_u16(b + 12, (uint16_t)(int16_t)clampd(t, -32767.0, 32767.0));
    put_u16(b + 14, (uint16_t)(int16_t)clampd(w, -32767.0, 32767.0));
    put_u32(b + 16, (uint32_t)(int32_t)clampd(p, -2147483647.0, 2147483647.0));
    put_u16(b + 20, (uint16_t)(int16_t)clampd(kpr, 0.0, 32767.0));
    put_u16(b + 22, (uint16_t)(int16_t)clampd(kwr, 0.0, 32767.0));
    put_u32(b + 30, crc32_core(b, 7));
    return PyBytes_FromStringAndSize((const char *)b, COMMAND_SIZE);
}

static PyObject *crc(PyObject *self, PyObject *args) {
    Py_buffer data;
    int words;
    if (!PyArg_ParseTuple(args, "y*i", &data, &words)) return NULL;
    if (words < 0 || data.len < 4 * (Py_ssize_t)words) {
        PyBuffer_Release(&data);
        PyErr_SetString(PyExc_ValueError, "crc: data shorter than 4 * words");
        return NULL;
    }
    uint32_t c = crc32_core(data.buf, words);
    PyBuffer_Release(&data);
    return PyLong_FromUnsignedLong(c);
}

static PyMethodDef methods[] = {
    {"exchange_buses", exchange_buses, METH_VARARGS,
     "exchange_buses(fds, packets, ids, replies, timeouts_ms) -> ((done, nread, errno), ...)"},
    {"encode", encode, METH_VARARGS,
     "encode(motor_id, mode, tau, dq, q, kp, kd) -> 34 bytes, or None (invalid: encode in Python)"},
    {"crc32_core", crc, METH_VARARGS, "crc32_core(data, words) -> int (STM32 CRC, for tests)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_a1_exchange",
                                    "A1 bus hot path without the GIL.", -1, methods};

PyMODINIT_FUNC PyInit__a1_exchange(void) {
    crc_init();
    return PyModule_Create(&module);
}
