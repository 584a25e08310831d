"""SIGTERM and SIGHUP raise like Ctrl-C while a command runs (real signals, this process)."""

import os
import signal
import threading
import time

import pytest

from modelfree._interrupt import Terminated, exit_code, terminate_as_interrupt


def test_sigterm_raises_terminated_and_the_handler_comes_back():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated) as stop, terminate_as_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises out of the sleep at once
    assert stop.value.signum == signal.SIGTERM and str(stop.value) == "SIGTERM"
    assert isinstance(stop.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_hangup_the_process_ignores_stays_ignored(monkeypatch):
    monkeypatch.setattr(signal, "getsignal", _ignoring(signal.getsignal, signal.SIGHUP))
    installed = []
    monkeypatch.setattr(signal, "signal", lambda signum, handler: installed.append(signum))
    with terminate_as_interrupt():
        pass
    assert signal.SIGHUP not in installed and signal.SIGTERM in installed


def test_nothing_is_installed_outside_the_main_thread(monkeypatch):
    installed = []
    monkeypatch.setattr(signal, "signal", lambda signum, handler: installed.append(signum))

    def enter():
        with terminate_as_interrupt():
            pass

    thread = threading.Thread(target=enter)
    thread.start()
    thread.join()
    assert installed == []


@pytest.mark.parametrize(
    ("interrupt", "code"),
    [
        (KeyboardInterrupt(), 130),
        (Terminated(signal.SIGTERM), 143),
        (Terminated(signal.SIGHUP), 129),
    ],
)
def test_exit_code_is_128_plus_the_signal(interrupt, code):
    assert exit_code(interrupt) == code


def _ignoring(getsignal, ignored):
    return lambda signum: signal.SIG_IGN if signum == ignored else getsignal(signum)
