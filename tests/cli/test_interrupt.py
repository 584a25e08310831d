"""SIGTERM and SIGHUP raise like Ctrl-C while a command runs (real signals, this process)."""

import os
import pickle
import signal
import threading
import time

import pytest

from modelfree._interrupt import Terminated, exit_code, handling, terminate_as_interrupt


def test_sigterm_raises_terminated_and_the_handler_comes_back() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated) as stop, terminate_as_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises out of the sleep at once
    assert stop.value.signum == signal.SIGTERM and str(stop.value) == "SIGTERM"
    assert isinstance(stop.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_second_signal_does_not_cut_the_clean_up_short() -> None:
    """A closed terminal sends SIGHUP twice (the kernel, then the shell)."""
    cleaned = []
    with pytest.raises(Terminated) as stop, terminate_as_interrupt():
        try:
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(5)
        except Terminated:
            os.kill(os.getpid(), signal.SIGHUP)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # both delivered here, to a handler that does nothing
            cleaned.append("the clean-up ran to its end")
            raise
    assert cleaned == ["the clean-up ran to its end"] and stop.value.signum == signal.SIGHUP


def test_the_handlers_come_back_with_the_signals_blocked(monkeypatch) -> None:
    """No signal can land between two restorations (and raise out of the ``finally``)."""
    events = []
    install, mask = signal.signal, signal.pthread_sigmask

    def recorded_signal(signum, handler):
        events.append(("signal", signum))
        return install(signum, handler)

    def recorded_mask(how, signums):
        events.append(("mask", how))
        return mask(how, signums)

    monkeypatch.setattr(signal, "signal", recorded_signal)
    monkeypatch.setattr(signal, "pthread_sigmask", recorded_mask)
    with handling((signal.SIGTERM, signal.SIGHUP), lambda *_: None):
        events.append("block runs")
    restore = events[events.index("block runs") + 1 :]
    assert restore == [
        ("mask", signal.SIG_BLOCK),
        ("signal", signal.SIGTERM),
        ("signal", signal.SIGHUP),
        ("mask", signal.SIG_UNBLOCK),
    ]


def test_a_hangup_the_process_ignores_stays_ignored(monkeypatch) -> None:
    monkeypatch.setattr(signal, "getsignal", _ignoring(signal.getsignal, signal.SIGHUP))
    installed = []
    monkeypatch.setattr(signal, "signal", lambda signum, handler: installed.append(signum))
    with terminate_as_interrupt():
        pass
    assert signal.SIGHUP not in installed and signal.SIGTERM in installed


def test_nothing_is_installed_outside_the_main_thread(monkeypatch) -> None:
    installed = []
    monkeypatch.setattr(signal, "signal", lambda signum, handler: installed.append(signum))

    def enter() -> None:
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
def test_exit_code_is_128_plus_the_signal(interrupt: KeyboardInterrupt, code: int) -> None:
    assert exit_code(interrupt) == code


def test_terminated_survives_pickling() -> None:
    copy = pickle.loads(pickle.dumps(Terminated(signal.SIGTERM)))
    assert (copy.signum, str(copy)) == (signal.SIGTERM, "SIGTERM")


def _ignoring(getsignal, ignored):
    return lambda signum: signal.SIG_IGN if signum == ignored else getsignal(signum)
