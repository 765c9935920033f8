"""The simulated participant's parts that do not depend on it: its behaviour model, the route, the actors.

:mod:`study.sim.model` holds every number of the behaviour model,
:mod:`study.sim.navigator` the route through the room, :mod:`study.sim.actors`
what the participant does in each condition. The participant itself
(:class:`study.participant_sim.SimulatedParticipant`) imports them; they never
import it (an actor is typed against :class:`study.sim.actors.ActingParticipant`).
"""
