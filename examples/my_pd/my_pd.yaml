# The paper's 2-link arm and trajectory, run by the my_pd plug-in.
#   pip install -e examples/my_pd && drake-fxt simulate --config examples/my_pd/my_pd.yaml
scenario:
  t_final: 5.0
controller:
  kind: my_pd
  my_pd:
    kp: [900.0, 900.0]
    kd: [60.0, 60.0]
