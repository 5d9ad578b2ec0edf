<?xml version="1.0"?>
<!--
  Several namespaced TurtleBot3 Burgers (turtle_0, turtle_1, ...) sharing one map, each with
  robot_state_publisher, fake_localization and move_base_node, on Noetic's navigation stack or
  NimbleNav's stand-ins, in NimbleNav's simulator, stage_ros, or on real robots; rviz optional.

    roslaunch nimblenav multi_turtle.launch                        # 2 robots, defaults below
    roslaunch nimblenav multi_turtle.launch num_robots:=4 nav:=ros sim:=lite
    roslaunch nimblenav multi_turtle.launch robots:=$(rospack find nimblenav)/config/robots/two.yaml
    roslaunch nimblenav multi_turtle.launch image:=overhead.png    # map generated first
    roslaunch nimblenav multi_turtle.launch uav:=udpin:0.0.0.0:14550 robots:=fleet.yaml sim:=none
                                                   # live map from the drone's captures (include/uav.launch)
    roslaunch nimblenav multi_turtle.launch image:=overhead.png map_rule:=paper sigma_rule:=paper

  roslaunch XML cannot loop over robots, so while this file loads it runs expand_fleet
  (nimblenav/fleet/expand.py) through a <param command>, which writes the expanded fleet launch
  file (plus its rviz config and stage world) under out_dir; the <include> below reads it.
  `rosparam get /nimblenav/fleet` shows what was generated and which stack `nav:=auto` chose.
-->
<launch>
  <arg name="num_robots" default="2" doc="robots placed automatically on free space (ignored with robots:=)"/>
  <arg name="robots" default="" doc="robots YAML: names, initial poses, optional machine (address, user, env_loader)"/>
  <arg name="map" default="$(find nimblenav)/maps/test/room.yaml" doc="map_server YAML shared by every robot"/>
  <arg name="image" default="" doc="overhead image: if set, the map is generated from it first (overrides map:=)"/>
  <arg name="uav" default="" doc="vehicle connection string: if set, the map is live, made from each capture of the UAV (include/uav.launch; needs robots:=)"/>
  <arg name="uav_simulate" default="false" doc="with uav:=udpin:127.0.0.1:PORT, fly the fake vehicle and a simulated camera (no drone)"/>
  <arg name="method" default="controlled" doc="segmentation for image:=, controlled | unet"/>
  <arg name="checkpoint" default="" doc="U-Net weights for method:=unet (empty: the checkpoint that ships with NimbleNav, trained on generated road scenes only)"/>
  <arg name="map_rule" default="refined" doc="controlled map for image:=, refined | paper (the paper's literal Otsu map)"/>
  <arg name="sigma_rule" default="opencv" doc="blur sigma for image:=, opencv (8.6, what the paper's code ran) | paper (its printed formula, 7.8)"/>
  <arg name="map_args" default="" doc="extra generate_map options for image:= (e.g. --scale ..., --checkpoint ..., --relative-threshold ...); they win over the args above"/>
  <arg name="nav" default="auto" doc="ros | lite | auto (ros if move_base, map_server and fake_localization are installed; on Debian 12 ./setup.sh --upstream builds them)"/>
  <arg name="sim" default="lite" doc="lite (NimbleNav's simulator) | stage (stage_ros) | none (real robots)"/>
  <arg name="rviz" default="$(eval optenv('DISPLAY', '') != '')" doc="true | false (default: true when there is a display)"/>
  <arg name="stage_gui" default="false"/>
  <arg name="config_dir" default="" doc="navigation YAMLs (default: this package's config/)"/>
  <arg name="check_installed" default="true"
       doc="false: write the fleet even where nav:=ros / sim:=stage are not installed here (to run it elsewhere)"/>
  <arg name="use_sim_time" default="$(eval sim != 'none')" doc="both simulators publish /clock"/>
  <arg name="out_dir" default="$(eval optenv('ROS_HOME', env('HOME') + '/.ros') + '/nimblenav')"
       doc="where the generated map, fleet launch, rviz config and stage world go"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>

  <!-- 1. The map, from an overhead image if one is given (generated before anything starts). -->
  <arg name="_generated_map" value="$(arg out_dir)/generated_map"/>
  <param if="$(eval image != '')" name="/nimblenav/generated_map"
         command="$(find nimblenav)/scripts/generate_map --image '$(arg image)' --method $(arg method) --checkpoint '$(arg checkpoint)' --map-rule $(arg map_rule) --sigma-rule $(arg sigma_rule) --out '$(arg _generated_map)' $(arg map_args)"/>
  <arg name="_map" value="$(eval map if image == '' else _generated_map + '.yaml')"/>

  <!-- 2. The fleet, expanded now into $(arg _fleet) (one file per launch: $(anon) keeps
       concurrent launches apart; files older than a day are pruned). -->
  <arg name="_fleet" value="$(arg out_dir)/$(anon fleet).launch"/>
  <arg name="_live_map" value="$(eval uav != '')"/>
  <param name="/nimblenav/fleet"
         command="$(find nimblenav)/scripts/expand_fleet --out '$(arg _fleet)' --robots '$(arg robots)' --num-robots $(arg num_robots) --map '$(arg _map)' --nav $(arg nav) --sim $(arg sim) --rviz $(arg rviz) --stage-gui $(arg stage_gui) --config-dir '$(arg config_dir)' --check-installed $(arg check_installed) --live-map $(arg _live_map)"/>

  <!-- 3. With uav:=, the UAV's bridge, the live map and the robots' poses from the picture. -->
  <include if="$(eval uav != '')" file="$(find nimblenav)/launch/include/uav.launch">
    <arg name="uav" value="$(arg uav)"/>
    <arg name="robots" value="$(arg robots)"/>
    <arg name="method" value="$(arg method)"/>
    <arg name="checkpoint" value="$(arg checkpoint)"/>
    <arg name="map_rule" value="$(arg map_rule)"/>
    <arg name="sigma_rule" value="$(arg sigma_rule)"/>
    <arg name="out_dir" value="$(arg out_dir)"/>
    <arg name="simulate" value="$(arg uav_simulate)"/>
    <!-- the simulated camera: 1280 x 960 px, f = 1100 px, flown to 8.5 m (the whole arena in view) -->
    <arg name="focal_px" value="$(eval 1100.0 if uav_simulate else 0.0)"/>
    <arg name="image_width" value="$(eval 1280 if uav_simulate else 3280)"/>
    <arg name="image_height" value="$(eval 960 if uav_simulate else 2464)"/>
    <arg name="takeoff_altitude" value="$(eval 8.5 if uav_simulate else 20.0)"/>
  </include>
  <!-- 4. Map server (unless the map is live), simulator, one robot.launch per robot, rviz. -->
  <include file="$(arg _fleet)"/>
</launch>
