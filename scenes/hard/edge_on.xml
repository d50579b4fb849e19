<!-- Hard case: receivers seen edge-on. The camera's eye lies in the plane of the
     zero-thickness wall at x = 0 (a film of odd width puts a pixel column exactly
     in that plane); a second wall is 0.5 degrees from edge-on, and the ground is
     seen at 89 degrees near the horizon. Directional light 0 shines across the
     walls; directional light 1 travels in the plane of the first wall (its shadow
     has zero width). Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="60"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="200"/>
        <transform name="to_world">
            <lookat origin="0, 1, 6" target="0, 0.9, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="321"/>
            <integer name="height" value="241"/>
        </film>
    </sensor>

    <emitter type="directional" id="across">
        <vector name="direction" value="1, -1, -0.3"/>
    </emitter>
    <emitter type="directional" id="in_wall_plane">
        <vector name="direction" value="0, -1, -0.5"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale x="6" y="60" z="1"/>
            <rotate x="1" angle="-90"/>
            <translate x="0" y="0" z="-50"/>
        </transform>
    </shape>
    <shape type="rectangle" id="wall_edge_on">
        <transform name="to_world">
            <scale x="2" y="1" z="1"/>
            <rotate y="1" angle="90"/>
            <translate x="0" y="1" z="0"/>
        </transform>
    </shape>
    <shape type="rectangle" id="wall_half_degree">
        <transform name="to_world">
            <scale x="2" y="0.8" z="1"/>
            <rotate y="1" angle="90.5"/>
            <translate x="1.5" y="0.8" z="-1"/>
        </transform>
    </shape>
</scene>
