"""cycle-runner: co-simulate robot-arm trajectory controllers as FMUs and learn a repetitive assembly cycle."""

__version__ = "0.1.0"
