<!-- Hard case: degenerate (zero-area) and sliver triangles, from ply files made by
     scripts/make_meshes.py. The floor is a fan of 1024 slivers around its centre
     plus 96 zero-area triangles (collinear or with a repeated vertex: the loader
     drops them and says so); the caster is a standing disk of 512 fan slivers
     (shadow rays through its middle meet hundreds of shared edges) with 3-unit
     needles 1e-4 wide beside it. Spot light 0, directional light 1.
     Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="4.5, 4.5, 6.5" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="40"/>
        <transform name="to_world">
            <lookat origin="1, 5, -4" target="0, 0, 1" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="directional" id="sun">
        <vector name="direction" value="-0.3, -1, 0.8"/>
    </emitter>

    <shape type="ply" id="sliver_floor">
        <string name="filename" value="../meshes/sliver_floor.ply"/>
    </shape>
    <shape type="ply" id="sliver_fan">
        <string name="filename" value="../meshes/sliver_fan.ply"/>
    </shape>
</scene>
