"""The stub files that ``homework init`` copies into a student's workspace (one per chapter).

They are importable as modules so that the tests can check every stub: it raises
NotImplementedError and has the signature of the package function it stands for.
"""
