"""A Ctrl-C while ``u2dmarkov`` starts (its imports take up to a second on a loaded machine)
is one line and status 130, not a traceback of the import machinery (issue 15, class 4/7).

Python's own start-up (``site`` and the ``.pth`` files, before any of the package runs) is
outside the package's reach: a SIGINT there still gives Python's traceback.
"""
import signal
import subprocess
import sys
import textwrap

#: Seconds to wait for a child that should end at once (generous: a loaded CI machine).
WAIT_S = 60

_CHILD = textwrap.dedent("""
    import signal, sys, time
    from u2dmarkov.util.signals import exit_while_starting
    exit_while_starting(130, "u2dmarkov: interrupted")
    print("importing", flush=True)
    time.sleep(30)          # stands for the commands' imports
    print("not interrupted", flush=True)
""")


def _interrupted_while_starting(code, preexec=None):
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=preexec)
    assert p.stdout.readline() == "importing\n"
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=WAIT_S)
    finally:
        p.kill()
    return p.returncode, out, err


def test_sigint_while_starting_is_one_line_and_130():
    code, out, err = _interrupted_while_starting(_CHILD)
    assert (code, out, err) == (130, "", "u2dmarkov: interrupted\n")


def test_an_ignored_sigint_stays_ignored():
    """A background job of a non-interactive shell starts with SIGINT ignored: so it stays."""
    code, out, err = _interrupted_while_starting(
        _CHILD.replace("time.sleep(30)", "time.sleep(1)"),
        preexec=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert code == 0 and out == "not interrupted\n" and err == ""


def test_the_command_installs_it_before_its_imports_and_main_restores_it():
    probe = textwrap.dedent("""
        import signal, sys
        import u2dmarkov.cli.main as m
        print(type(signal.getsignal(signal.SIGINT)).__name__)
        try:
            m.main(["--version"])
        except SystemExit:
            pass
        print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    """)
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       timeout=WAIT_S)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "_ExitAtOnce" and lines[-1] == "True"
