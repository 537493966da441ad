import numpy as np
from pydrake.all import (AddMultibodyPlantSceneGraph, Adder, ApplySimulatorConfig, DiagramBuilder,
                         MatrixGain, Saturation, Simulator, Sine, VectorLogSink)

import drake_fxt
from drake_fxt.config import load_config
from drake_fxt.plant.model import load_model
from drake_fxt.trajectories import desired_state_source, waypoint_trajectory

cfg = load_config("panda")
sc, n, u_max = cfg.scenario, cfg.n, cfg.u_max()
builder = DiagramBuilder()
plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)  # your station's plant
arm = load_model(sc.model, ".", plant)  # the Panda and its gripper (fingers locked closed)
model = load_model(sc.model, ".").plant  # the controller's own model: the 7 arm joints
add = builder.AddNamedSystem  # every system by name, every port by name
ctrl = add("controller", drake_fxt.MakeFixedTimeController(model, cfg.controller.params))
rows = [*arm.position_indices, *(plant.num_positions() + i for i in arm.velocity_indices)]
pick = add("arm_state", MatrixGain(np.eye(plant.num_multibody_states())[rows]))  # arm [q; qdot]
path = waypoint_trajectory(sc.q_desired.waypoints.times, sc.q_desired.waypoints.positions)
desired = add("desired", desired_state_source(path))
sat = add("saturation", Saturation(-u_max, u_max))
tau = add("torque", Adder(2, n))
for out, into in [(plant.get_state_output_port(), pick.GetInputPort("u0")),
                  (pick.GetOutputPort("y0"), ctrl.GetInputPort("plant_state")),
                  (desired.GetOutputPort("y0"), ctrl.GetInputPort("desired_state")),
                  (ctrl.GetOutputPort("commanded_torque"), sat.GetInputPort("u0")),
                  (sat.GetOutputPort("y0"), ctrl.GetInputPort("applied_torque")),
                  (sat.GetOutputPort("y0"), tau.GetInputPort("u0")),
                  (add("disturbance", Sine(sc.disturbance_amplitude, 1.0, 0.0, n)).GetOutputPort(
                      "y0"), tau.GetInputPort("u1")),
                  (tau.GetOutputPort("sum"), plant.get_actuation_input_port()),
                  (pick.GetOutputPort("y0"), add("log", VectorLogSink(2 * n, 0.001)).GetInputPort(
                      "data"))]:
    builder.Connect(out, into)
sim = Simulator(builder.Build())
ApplySimulatorConfig(cfg.simulator, sim)
plant.SetPositions(plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), sc.q0)
sim.AdvanceTo(sc.t_final)
