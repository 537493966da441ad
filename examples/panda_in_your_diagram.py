from pydrake.all import (AddMultibodyPlantSceneGraph, Adder, ApplySimulatorConfig, DiagramBuilder,
                         MatrixGain, Saturation, Simulator, Sine, VectorLogSink)
import drake_fxt
from drake_fxt.config import load_config
from drake_fxt.plant.model import load_model
from drake_fxt.trajectories import desired_state_source, waypoint_trajectory

cfg = load_config("panda")
sc, n, u_max, wp = cfg.scenario, cfg.n, cfg.u_max(), cfg.scenario.q_desired.waypoints
builder = DiagramBuilder()
plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)  # your station's plant
load_model(sc.model, ".", plant)  # the Panda with its gripper (the fingers locked closed)
model = load_model(sc.model, ".").plant  # the controller's own model: the 7 arm joints
add, get = builder.AddNamedSystem, builder.GetSubsystemByName
add("controller", drake_fxt.MakeFixedTimeController(model, cfg.controller.params))
joints = [plant.GetJointByName(j).index() for j in sc.model.joints]  # the arm's, in order
add("arm", MatrixGain(plant.MakeStateSelectorMatrix(joints)))  # [q; qdot] of the arm alone
add("desired", desired_state_source(waypoint_trajectory(wp.times, wp.positions), "desired"))
add("saturation", Saturation(-u_max, u_max)), add("torque", Adder(2, n))
add("disturbance", Sine(sc.disturbance_amplitude, 1, 0, n)), add("log", VectorLogSink(2 * n, 1e-3))
wires = """plant.state arm.u0  arm.y0 controller.plant_state  arm.y0 log.data  desired.y0
controller.desired_state  controller.commanded_torque saturation.u0  saturation.y0 torque.u0
saturation.y0 controller.applied_torque  disturbance.y0 torque.u1  torque.sum plant.actuation"""
for (src, out), (dst, inp) in zip(*[(w.split(".") for w in wires.split())] * 2, strict=True):
    builder.Connect(get(src).GetOutputPort(out), get(dst).GetInputPort(inp))
sim = Simulator(builder.Build())
ApplySimulatorConfig(cfg.simulator, sim)
plant.SetPositions(plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), sc.q0)
sim.AdvanceTo(sc.t_final)
