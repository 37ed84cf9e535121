"""The platoon's model: parameters, the control laws and vehicle dynamics as plug-ins (:mod:`.laws`,
:mod:`.dynamics`, written as :mod:`.spec` has it), the sampled-data law, the matrices and the theory.
"""
