"""`cycle-runner export`: the three FMUs and an SSP 1.0 archive of one assembly cycle, for
co-simulation tools that run FMUs without this project (libcosim, Ecos, OMSimulator, ...).

bake: a scenario's cycle -> the player's table and the FMUs' start values, built;
ssp: the SSP archive (SystemStructure.ssd, the parameter values, the FMUs);
readme: the README of the export folder and the two example run scripts;
command: the command line.
"""
