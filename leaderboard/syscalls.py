"""Syscall numbers of the detector's seccomp allowlist (:mod:`leaderboard.sandbox`), per
architecture: the names the filter allows or checks, and nothing else.

Generated from the kernel's UAPI headers (``asm/unistd_64.h`` for x86_64, ``asm-generic/unistd.h``
for aarch64, which has no legacy calls such as ``open`` or ``fork``); a syscall missing from a
table is simply not allowed there. ``tests/test_leaderboard_hostile.py`` checks the x86_64 table
against the installed header when there is one."""

from __future__ import annotations

NUMBERS: dict[str, dict[str, int]] = {
    "x86_64": {
        "read": 0, "write": 1, "open": 2, "close": 3, "stat": 4, "fstat": 5, "lstat": 6,
        "poll": 7, "lseek": 8, "mmap": 9, "mprotect": 10, "munmap": 11, "brk": 12,
        "rt_sigaction": 13, "rt_sigprocmask": 14, "rt_sigreturn": 15, "ioctl": 16,
        "pread64": 17, "pwrite64": 18, "readv": 19, "writev": 20, "access": 21, "pipe": 22,
        "select": 23, "sched_yield": 24, "mremap": 25, "msync": 26, "madvise": 28, "dup":
        32, "dup2": 33, "pause": 34, "nanosleep": 35, "getitimer": 36, "alarm": 37,
        "setitimer": 38, "getpid": 39, "sendfile": 40, "socket": 41, "socketpair": 53,
        "clone": 56, "fork": 57, "vfork": 58, "execve": 59, "exit": 60, "wait4": 61, "kill":
        62, "uname": 63, "fcntl": 72, "flock": 73, "fsync": 74, "fdatasync": 75, "truncate":
        76, "ftruncate": 77, "getdents": 78, "getcwd": 79, "chdir": 80, "fchdir": 81,
        "rename": 82, "mkdir": 83, "rmdir": 84, "creat": 85, "link": 86, "unlink": 87,
        "symlink": 88, "readlink": 89, "chmod": 90, "fchmod": 91, "chown": 92, "fchown": 93,
        "lchown": 94, "umask": 95, "gettimeofday": 96, "getrlimit": 97, "getrusage": 98,
        "sysinfo": 99, "times": 100, "getuid": 102, "getgid": 104, "setuid": 105, "setgid":
        106, "geteuid": 107, "getegid": 108, "setpgid": 109, "getppid": 110, "getpgrp": 111,
        "setsid": 112, "setreuid": 113, "setregid": 114, "getgroups": 115, "setgroups": 116,
        "setresuid": 117, "getresuid": 118, "setresgid": 119, "getresgid": 120, "getpgid":
        121, "setfsuid": 122, "setfsgid": 123, "getsid": 124, "capget": 125, "capset": 126,
        "rt_sigpending": 127, "rt_sigtimedwait": 128, "rt_sigqueueinfo": 129,
        "rt_sigsuspend": 130, "sigaltstack": 131, "utime": 132, "statfs": 137, "fstatfs":
        138, "getpriority": 140, "setpriority": 141, "sched_setparam": 142,
        "sched_getparam": 143, "sched_setscheduler": 144, "sched_getscheduler": 145,
        "sched_get_priority_max": 146, "sched_get_priority_min": 147,
        "sched_rr_get_interval": 148, "mlock": 149, "munlock": 150, "mlockall": 151,
        "munlockall": 152, "prctl": 157, "arch_prctl": 158, "setrlimit": 160, "sync": 162,
        "gettid": 186, "getxattr": 191, "lgetxattr": 192, "fgetxattr": 193, "listxattr":
        194, "llistxattr": 195, "flistxattr": 196, "tkill": 200, "time": 201, "futex": 202,
        "sched_setaffinity": 203, "sched_getaffinity": 204, "set_thread_area": 205,
        "get_thread_area": 211, "epoll_create": 213, "getdents64": 217, "set_tid_address":
        218, "restart_syscall": 219, "timer_create": 222, "timer_settime": 223,
        "timer_gettime": 224, "timer_getoverrun": 225, "timer_delete": 226, "clock_gettime":
        228, "clock_getres": 229, "clock_nanosleep": 230, "exit_group": 231, "epoll_wait":
        232, "epoll_ctl": 233, "tgkill": 234, "utimes": 235, "mbind": 237, "set_mempolicy":
        238, "get_mempolicy": 239, "waitid": 247, "ioprio_set": 251, "ioprio_get": 252,
        "openat": 257, "mkdirat": 258, "fchownat": 260, "futimesat": 261, "newfstatat": 262,
        "unlinkat": 263, "renameat": 264, "linkat": 265, "symlinkat": 266, "readlinkat":
        267, "fchmodat": 268, "faccessat": 269, "pselect6": 270, "ppoll": 271,
        "set_robust_list": 273, "get_robust_list": 274, "splice": 275, "tee": 276,
        "sync_file_range": 277, "vmsplice": 278, "utimensat": 280, "epoll_pwait": 281,
        "signalfd": 282, "timerfd_create": 283, "eventfd": 284, "fallocate": 285,
        "timerfd_settime": 286, "timerfd_gettime": 287, "signalfd4": 289, "eventfd2": 290,
        "epoll_create1": 291, "dup3": 292, "pipe2": 293, "preadv": 295, "pwritev": 296,
        "rt_tgsigqueueinfo": 297, "prlimit64": 302, "syncfs": 306, "getcpu": 309,
        "sched_setattr": 314, "sched_getattr": 315, "renameat2": 316, "seccomp": 317,
        "getrandom": 318, "memfd_create": 319, "execveat": 322, "membarrier": 324, "mlock2":
        325, "copy_file_range": 326, "pkey_mprotect": 329, "pkey_alloc": 330, "pkey_free":
        331, "statx": 332, "rseq": 334, "pidfd_send_signal": 424, "pidfd_open": 434,
        "clone3": 435, "close_range": 436, "openat2": 437, "faccessat2": 439,
        "epoll_pwait2": 441, "futex_waitv": 449,
    },
    "aarch64": {
        "getxattr": 8, "lgetxattr": 9, "fgetxattr": 10, "listxattr": 11, "llistxattr": 12,
        "flistxattr": 13, "getcwd": 17, "eventfd2": 19, "epoll_create1": 20, "epoll_ctl":
        21, "epoll_pwait": 22, "dup": 23, "dup3": 24, "fcntl": 25, "ioctl": 29,
        "ioprio_set": 30, "ioprio_get": 31, "flock": 32, "mkdirat": 34, "unlinkat": 35,
        "symlinkat": 36, "linkat": 37, "renameat": 38, "statfs": 43, "fstatfs": 44,
        "truncate": 45, "ftruncate": 46, "fallocate": 47, "faccessat": 48, "chdir": 49,
        "fchdir": 50, "fchmod": 52, "fchmodat": 53, "fchownat": 54, "fchown": 55, "openat":
        56, "close": 57, "pipe2": 59, "getdents64": 61, "lseek": 62, "read": 63, "write":
        64, "readv": 65, "writev": 66, "pread64": 67, "pwrite64": 68, "preadv": 69,
        "pwritev": 70, "sendfile": 71, "pselect6": 72, "ppoll": 73, "signalfd4": 74,
        "vmsplice": 75, "splice": 76, "tee": 77, "readlinkat": 78, "newfstatat": 79,
        "fstat": 80, "sync": 81, "fsync": 82, "fdatasync": 83, "sync_file_range": 84,
        "timerfd_create": 85, "timerfd_settime": 86, "timerfd_gettime": 87, "utimensat": 88,
        "capget": 90, "capset": 91, "exit": 93, "exit_group": 94, "waitid": 95,
        "set_tid_address": 96, "futex": 98, "set_robust_list": 99, "get_robust_list": 100,
        "nanosleep": 101, "getitimer": 102, "setitimer": 103, "timer_create": 107,
        "timer_gettime": 108, "timer_getoverrun": 109, "timer_settime": 110, "timer_delete":
        111, "clock_gettime": 113, "clock_getres": 114, "clock_nanosleep": 115,
        "sched_setparam": 118, "sched_setscheduler": 119, "sched_getscheduler": 120,
        "sched_getparam": 121, "sched_setaffinity": 122, "sched_getaffinity": 123,
        "sched_yield": 124, "sched_get_priority_max": 125, "sched_get_priority_min": 126,
        "sched_rr_get_interval": 127, "restart_syscall": 128, "kill": 129, "tkill": 130,
        "tgkill": 131, "sigaltstack": 132, "rt_sigsuspend": 133, "rt_sigaction": 134,
        "rt_sigprocmask": 135, "rt_sigpending": 136, "rt_sigtimedwait": 137,
        "rt_sigqueueinfo": 138, "rt_sigreturn": 139, "setpriority": 140, "getpriority": 141,
        "setregid": 143, "setgid": 144, "setreuid": 145, "setuid": 146, "setresuid": 147,
        "getresuid": 148, "setresgid": 149, "getresgid": 150, "setfsuid": 151, "setfsgid":
        152, "times": 153, "setpgid": 154, "getpgid": 155, "getsid": 156, "setsid": 157,
        "getgroups": 158, "setgroups": 159, "uname": 160, "getrlimit": 163, "setrlimit":
        164, "getrusage": 165, "umask": 166, "prctl": 167, "getcpu": 168, "gettimeofday":
        169, "getpid": 172, "getppid": 173, "getuid": 174, "geteuid": 175, "getgid": 176,
        "getegid": 177, "gettid": 178, "sysinfo": 179, "socket": 198, "socketpair": 199,
        "brk": 214, "munmap": 215, "mremap": 216, "clone": 220, "execve": 221, "mmap": 222,
        "mprotect": 226, "msync": 227, "mlock": 228, "munlock": 229, "mlockall": 230,
        "munlockall": 231, "madvise": 233, "mbind": 235, "get_mempolicy": 236,
        "set_mempolicy": 237, "rt_tgsigqueueinfo": 240, "wait4": 260, "prlimit64": 261,
        "syncfs": 267, "sched_setattr": 274, "sched_getattr": 275, "renameat2": 276,
        "seccomp": 277, "getrandom": 278, "memfd_create": 279, "execveat": 281,
        "membarrier": 283, "mlock2": 284, "copy_file_range": 285, "pkey_mprotect": 288,
        "pkey_alloc": 289, "pkey_free": 290, "statx": 291, "rseq": 293, "pidfd_send_signal":
        424, "pidfd_open": 434, "clone3": 435, "close_range": 436, "openat2": 437,
        "faccessat2": 439, "epoll_pwait2": 441, "futex_waitv": 449,
    },
}
