"""Reading results: the ``.hev`` xarray accessor, drive-phase classification and the plotting functions
(matplotlib is imported only inside them).

May use ``dp`` (the trajectory vocabulary) and everything below it.
"""
