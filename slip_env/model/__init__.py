"""The paper's model, and nothing else: participants (Tables 1-5), the open modelling choices,
the array layouts, the compiled kernel (the fast integrator) and the scipy reference integrator.

Nothing here knows about Gymnasium, tuners or files other than participant TOMLs.
"""
