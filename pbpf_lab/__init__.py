"""pbpf_lab: vision-based robot path planning, made tangible.

An overhead camera image becomes circular obstacles (a generalized matched filter correlated
in the frequency domain), a path is planned among them by the pseudo-bacterial potential
field (an artificial potential field whose gains a pseudo-bacterial genetic algorithm
evolves), and the path becomes rotate-and-advance commands.

The stages are modules named for what they do; the command line is ``pbpf-lab``.
"""

__version__ = "0.1.0"
